"""The OpenGL peer of the benchmarks: Mesa llvmpipe with one thread, in a subprocess.

The peer runs in a subprocess so that ``LP_NUM_THREADS=0`` (one thread) is set before
the context exists; it inherits the benchmark's processor pinning. A peer is described
by arrays written to an ``.npz`` file (uploaded to GL once, before any timing) and a
setup function ``module:function`` that builds its vertex arrays; the generic part here
owns the context, the framebuffer (an optional RGB32F colour attachment, an R32I triangle
id attachment and a 24-bit depth buffer), the depth test (``GL_LESS``: the first drawn,
lowest index, wins a tie, as in the Z-buffer) and the timed draw: clear, draw, glFinish,
read back.

Image rows go to window rows unchanged (NDC y = 2 y / H - 1), so read-back row 0 is
image row 0; the mirror turns the image's front faces clockwise in window space.
moderngl clears every attachment with the float clear colour's bit pattern, so the id
attachment holds triangle + 1 and 0 for none (clear colour 0).

Protocol: the subprocess prints one JSON line when the context exists (renderer, threads
it started) and ``ready`` when the peer is set up, then answers lines on stdin: ``warm
NAME`` warms draw NAME up (``warm_up``), ``time NAME`` draws once and prints the seconds,
``save NAME PATH`` writes NAME's last read-back to an ``.npz`` (ids int64 with -1 for
none, depth, rgb), ``quit`` ends.
"""

from __future__ import annotations

import importlib
import importlib.util
import json
import os
import subprocess
import sys
import time
from contextlib import contextmanager
from dataclasses import dataclass

import numpy as np

from .timing import interleaved, warm_up


class PeerError(RuntimeError):
    """The OpenGL peer ended or could not start (the message is its last line of stderr)."""


class SetupError(PeerError):
    """The OpenGL context works but the peer's set-up failed (a shader, a buffer): a bug, not
    a missing driver."""


def gl_available() -> str | None:
    """None when moderngl is importable, else why the OpenGL peer cannot run."""
    if importlib.util.find_spec("moderngl") is None:
        return "moderngl is not installed (pip install 'raster[bench]')"
    return None


def clip_coordinates(xy, depth, width, height):
    """(T*3, 4) float32 clip-space vertices whose w is the camera z, for GL's depth test.

    Image y maps to NDC y without a flip (see the module docstring). Depth goes to NDC
    with the perspective mapping between near/far just around the scene's range.
    """
    near, far = 0.99 * float(depth.min()), 1.01 * float(depth.max())
    x_ndc = 2.0 * xy[..., 0] / width - 1.0
    y_ndc = 2.0 * xy[..., 1] / height - 1.0
    z_clip = ((far + near) * depth - 2.0 * far * near) / (far - near)
    clip = np.stack([x_ndc * depth, y_ndc * depth, z_clip, depth], axis=-1)
    return clip.reshape(-1, 4).astype(np.float32)


def _draws(ctx, setup, data):
    """The timed draw functions {name: draw() -> read-back arrays} of a peer."""
    import moderngl

    width, height = (int(v) for v in data["size"])
    passes, colour = setup(ctx, data)
    attachments = [ctx.renderbuffer((width, height), components=3, dtype="f4")] if colour else []
    attachments.append(ctx.renderbuffer((width, height), components=1, dtype="i4"))
    fbo = ctx.framebuffer(attachments, ctx.depth_renderbuffer((width, height)))
    fbo.use()
    ctx.enable(moderngl.DEPTH_TEST)
    ctx.depth_func = "<"

    def draw_with(vao):
        def draw():
            fbo.clear(depth=1.0)
            vao.render(moderngl.TRIANGLES)
            ctx.finish()
            out = {}
            if colour:
                out["rgb"] = np.frombuffer(fbo.read(components=3, attachment=0, dtype="f4"), np.float32)
            out["ids"] = np.frombuffer(fbo.read(components=1, attachment=len(attachments) - 1, dtype="i4"), np.int32)
            out["depth"] = np.frombuffer(fbo.read(components=1, attachment=-1, dtype="f4"), np.float32)
            return out
        return draw

    return {name: draw_with(vao) for name, vao in passes.items()}, (height, width)


def serve(path) -> int:
    """Subprocess entry: set up the peer described by ``path`` (.npz), then answer commands."""
    import moderngl

    threads_before = len(os.listdir("/proc/self/task"))
    ctx = moderngl.create_standalone_context(backend="egl", require=330)
    threads = len(os.listdir("/proc/self/task")) - threads_before
    print(json.dumps({"renderer": ctx.info["GL_RENDERER"], "threads": threads}), flush=True)
    data = np.load(path)
    module, function = str(data["setup"]).split(":")
    draws, shape = _draws(ctx, getattr(importlib.import_module(module), function), data)
    last = {}
    print("ready", flush=True)
    for line in sys.stdin:
        command, *args = line.split()
        if command == "warm":
            last[args[0]] = warm_up(draws[args[0]])
            print("ok", flush=True)
        elif command == "time":
            start = time.perf_counter()
            last[args[0]] = draws[args[0]]()
            print(time.perf_counter() - start, flush=True)
        elif command == "save":
            out = last[args[0]]
            arrays = {"ids": out["ids"].reshape(shape).astype(np.int64) - 1, "depth": out["depth"].reshape(shape)}
            if "rgb" in out:
                arrays["rgb"] = out["rgb"].reshape(*shape, 3)
            np.savez(args[1], **arrays)
            print("ok", flush=True)
        else:
            break
    return 0


class GLPeer:
    """An OpenGL peer in a subprocess (llvmpipe, one thread), set up by ``setup`` ("module:function",
    called as ``setup(ctx, data)`` -> ({draw name: vertex array}, colour attachment?)) from ``arrays``."""

    def __init__(self, name, setup, arrays, size, folder):
        self.folder, self.name = folder, name
        path = os.path.join(folder, f"{name}.npz")
        np.savez(path, setup=np.array(setup), size=np.array(size), **arrays)
        env = dict(os.environ, LP_NUM_THREADS="0")          # read when the context is created
        self.errors = open(os.path.join(folder, f"{name}.stderr"), "w+")
        self.proc = subprocess.Popen([sys.executable, "-c", "import sys; from raster.bench.gl import serve; "
                                      "sys.exit(serve(sys.argv[1]))", path],
                                     env=env, stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=self.errors,
                                     text=True)
        try:
            self.info = json.loads(self._answer())
        except (PeerError, ValueError):
            self.close()
            raise
        try:
            self._answer()
        except PeerError as exc:
            self.close()
            raise SetupError(str(exc)) from None

    def _answer(self):
        line = self.proc.stdout.readline()
        if not line:
            self.proc.wait()
            self.errors.seek(0)
            lines = self.errors.read().strip().splitlines() or ["no output"]
            raise PeerError(lines[-1])
        return line

    def _ask(self, command):
        try:
            self.proc.stdin.write(command + "\n")
            self.proc.stdin.flush()
        except OSError:                                     # it has ended: _answer says why
            pass
        return self._answer()

    def warm(self, draw):
        """Warm draw ``draw`` up (as :func:`raster.bench.timing.warm_up` does)."""
        self._ask(f"warm {draw}")

    def time(self, draw) -> float:
        """Seconds of one timed ``draw``: clear, draw, glFinish, read back."""
        return float(self._ask(f"time {draw}"))

    def result(self, draw) -> dict:
        """The last read-back of ``draw``: ids (H, W) int64 (-1: none), depth (H, W) float32 (window
        depth in [0, 1]) and, with a colour attachment, rgb (H, W, 3) float32."""
        path = os.path.join(self.folder, f"{self.name}-result.npz")
        self._ask(f"save {draw} {path}")
        with np.load(path) as data:
            return dict(data)

    def close(self):
        if self.proc.poll() is None:
            try:
                self.proc.stdin.write("quit\n")
                self.proc.stdin.close()
            except OSError:                                 # it has just ended
                pass
        self.proc.wait()
        self.errors.close()


@contextmanager
def started_peer(name, setup, arrays, size, folder, note):
    """Context of (peer, note): a running :class:`GLPeer` (closed on exit), or None and why not
    (``note`` itself when it is already set: the peer is not to run)."""
    peer = None
    if note is None:
        try:
            peer = GLPeer(name, setup, arrays, size, folder)
        except SetupError as exc:
            note = f"OpenGL peer set-up failed: {exc}"
        except (OSError, PeerError, ValueError) as exc:
            note = f"OpenGL peer unavailable: {exc}"
    try:
        yield peer, note
    finally:
        if peer is not None:
            peer.close()


@dataclass
class Paired:
    """Runs of one side and the peer's, timed in turn: ``median`` seconds, ``times`` and the last
    ``result`` of the timed function; ``gl_times`` and ``gl_result`` (:meth:`GLPeer.result`) of
    the peer ([] and None without one); ``failure``: why the peer stopped, or None."""

    median: float
    times: list
    result: object
    gl_times: list
    gl_result: dict | None
    failure: str | None


def time_against(peer, draw, fn, repeats) -> Paired:
    """Time ``fn`` and the peer's ``draw`` in turn (:func:`raster.bench.timing.interleaved`); if the
    peer fails, ``fn`` is timed alone and ``failure`` says why."""
    failure = None
    if peer is not None:
        try:
            median, times, result, gl_times = interleaved(fn, peer, draw, repeats)
            return Paired(median, times, result, gl_times, peer.result(draw), None)
        except PeerError as exc:
            failure = f"OpenGL peer failed: {exc}"
    median, times, result, _ = interleaved(fn, None, None, repeats)
    return Paired(median, times, result, [], None, failure)
