"""What a render writes: linear OpenEXR (:mod:`.exr`) and sRGB PNG previews (:mod:`.preview`)."""
