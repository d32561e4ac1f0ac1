"""Movie files from a stream of frames: GIF (Pillow), MP4 (ffmpeg), HTML (matplotlib's
JavaScript player), for :mod:`orchestrator.outputs.animate`.

Every writer takes the frames one at a time (``H x W x 4`` uint8 RGBA arrays, opaque) and keeps none
of them after encoding (GIF frames are reduced to the first frame's 256-colour palette and
only the rectangle that changed is stored), so a 1000-frame animation needs the memory of
one frame. The file is written under a temporary name beside the target and renamed into
place when complete: a failed or interrupted render leaves nothing. Each file carries
:data:`MARKER` (a GIF comment, an MP4 ``comment`` tag, an HTML comment) for whoever reads it,
but that text proves nothing: an existing file is replaced only if the marker of its
directory records it with the SHA-256 of the bytes this project wrote
(:func:`orchestrator.files.owns_file`, :func:`check_target`), so a user's file is never
overwritten, whatever it contains.
The same frames give the same bytes.
"""

import base64
import html
import io
import os
import shutil
import subprocess
from pathlib import Path

import numpy as np

from orchestrator.errors import ConfigError, OutputError

MARKER = b"written by agv-cosim animate"
SUFFIXES = (".gif", ".mp4", ".html")
MAX_GIF_FPS = 50.0  # GIF delays are centiseconds; viewers slow down delays below 2 cs
FFMPEG_HINT = ("install ffmpeg (e.g. `apt install ffmpeg`, `brew install ffmpeg`, or "
               "https://ffmpeg.org/download.html) or write a .gif or .html instead")


def check_target(out, fps=None, option="--out"):
    """ConfigError unless ``out`` can be written as a movie: a known suffix, ffmpeg on PATH
    for ``.mp4``, an existing directory to write into, and no file there unless this project
    wrote it (it carries :data:`MARKER`). ``option`` names the target in the message.
    Returns the path."""
    p = Path(out)
    suffix = p.suffix.lower()
    if suffix not in SUFFIXES:
        raise ConfigError(f"{option} {out}: unknown suffix {p.suffix or '(none)'!r}; an animation "
                          f"is one of {', '.join(SUFFIXES)}")
    if suffix == ".mp4" and shutil.which("ffmpeg") is None:
        raise ConfigError(f"{option} {out}: .mp4 needs ffmpeg, which is not on PATH: {FFMPEG_HINT}")
    if suffix == ".gif" and fps is not None and fps > MAX_GIF_FPS:
        raise ConfigError(f"--fps {fps:g}: a GIF plays at most {MAX_GIF_FPS:g} frames per "
                          "second (its delays are centiseconds); lower --fps or write .mp4/.html")
    if p.is_dir() or p.is_symlink():
        raise ConfigError(f"{option} {out}: is a directory or a link; name a {suffix} file")
    if not p.parent.is_dir():
        raise ConfigError(f"{option} {out}: the directory {p.parent} does not exist")
    from orchestrator.files import owns_file
    if p.exists() and not owns_file(p):
        raise ConfigError(f"{option} {out}: the file exists and was not written by this project "
                          "(the marker of its directory records no such file with these bytes); "
                          "choose a new name")
    if not os.access(p.parent, os.W_OK):
        raise ConfigError(f"{option} {out}: cannot write into {p.parent}")
    return p


def write_movie(out, frames, fps, title="agv-cosim"):
    """Write ``frames`` (an iterable of RGBA arrays) to ``out`` at ``fps`` by its suffix;
    return the number of frames written."""
    out = Path(out)
    writer = {".gif": _GifWriter, ".mp4": _Mp4Writer, ".html": _HtmlWriter}[out.suffix.lower()]
    from orchestrator.files import record_file, staged_file
    try:
        with staged_file(out) as tmp:  # a marked staging directory beside ``out``
            w = writer(str(tmp), fps, title)
            n = 0
            try:
                for frame in frames:
                    w.add(frame)
                    n += 1
            finally:
                w.close(ok=n > 0)
        record_file(out)  # its name and digest in the directory's marker, once it is in place
    except OSError as exc:
        raise OutputError(f"cannot write {out}: {exc.strerror or exc}") from None
    return n


CLEAR = 255  # the palette index of "unchanged" pixels in a GIF frame (transparent)


class _Palette:
    """The 256 colours every frame is mapped to: the first frame's 255 most frequent
    colours exactly (white, the reference, the artists' colours), ties by colour value;
    any other colour (an anti-aliased edge) to the nearest of them (squared RGB distance,
    lowest index on ties), remembered per colour. Entry :data:`CLEAR` is left for
    transparent pixels. (Pillow's own palette mapping works on a reduced colour cube and
    would turn white into a light grey.)"""

    def __init__(self, rgba):
        colours, counts = np.unique(_pixels(rgba), return_counts=True)
        self.keys = colours[np.argsort(-counts, kind="stable")[:CLEAR]]
        self.rgb = self.keys.view(np.uint8).reshape(-1, 4)[:, :3].astype(np.int64)
        self.known = dict(zip(self.keys.tolist(), range(len(self.keys))))

    def entries(self):
        """The palette as 768 integers (R, G, B per entry), :data:`CLEAR` magenta."""
        flat = self.rgb.ravel().tolist()
        return flat + [0] * (3 * CLEAR - len(flat)) + [255, 0, 255]

    def indices(self, rgba):
        """The palette index of every pixel of ``rgba`` (uint8 array)."""
        return self.of_keys(_pixels(rgba))

    def of_keys(self, keys):
        """The palette index of every pixel given as its uint32 key (any shape)."""
        uniq, inverse = np.unique(keys, return_inverse=True)
        new = [k for k in uniq.tolist() if k not in self.known]
        if new:
            rgb = np.array(new, dtype=np.uint32).view(np.uint8).reshape(-1, 4)[:, :3]
            d = ((rgb[:, None, :].astype(np.int64) - self.rgb[None, :, :]) ** 2).sum(axis=2)
            self.known.update(zip(new, np.argmin(d, axis=1).tolist()))
        lut = np.array([self.known[k] for k in uniq.tolist()], dtype=np.uint8)
        return lut[inverse.reshape(np.shape(keys))]

    def image(self, rgba):
        """A P-mode image of ``rgba`` in this palette."""
        from PIL import Image
        im = Image.fromarray(self.indices(rgba), "P")
        im.putpalette(self.entries())
        return im


def _pixels(rgba):
    """One uint32 per pixel (comparing four bytes at once)."""
    return np.ascontiguousarray(rgba).view(np.uint32)[..., 0]


def _delays_cs(k, fps):
    """Delay of frame k in centiseconds such that the first k+1 frames last (k+1)/fps
    to the nearest centisecond (real time even when 100/fps is not an integer)."""
    return round(100 * (k + 1) / fps) - round(100 * k / fps)


class _GifWriter:
    """An animated GIF written frame by frame: one global palette, each frame after the
    first only the rectangle that changed, its unchanged pixels transparent (disposal 1:
    drawn over the previous frame), which LZW compresses to almost nothing."""

    def __init__(self, path, fps, title):
        self.f, self.fps, self.k = open(path, "wb"), fps, 0
        self.palette = self.previous = None

    def add(self, rgb):
        from PIL import GifImagePlugin, Image
        h, w = rgb.shape[:2]
        box, extra = (0, 0, w, h), {}
        if self.palette is None:
            self.palette = _Palette(rgb)
            part = self.palette.image(rgb)
            header, _ = GifImagePlugin.getheader(part, info={"loop": 0, "comment": MARKER,
                                                             "optimize": False})
            self.f.write(b"".join(header))
        else:
            keys = _pixels(rgb)
            changed = keys != _pixels(self.previous)
            rows, cols = np.flatnonzero(changed.any(axis=1)), np.flatnonzero(changed.any(axis=0))
            if len(rows):  # only the rectangle that changed (mapped pixel by pixel: the same
                box = (int(cols[0]), int(rows[0]), int(cols[-1]) + 1, int(rows[-1]) + 1)
            else:  # indices as the whole frame would get); unchanged: one pixel, the delay kept
                box = (0, 0, 1, 1)
            window = (slice(box[1], box[3]), slice(box[0], box[2]))
            idx = np.full((box[3] - box[1], box[2] - box[0]), CLEAR, dtype=np.uint8)
            mask = changed[window]  # unchanged pixels stay CLEAR: they show the previous frame
            idx[mask] = self.palette.of_keys(keys[window][mask])
            part = Image.fromarray(idx, "P")
            extra = {"transparency": CLEAR}
        self.previous = rgb
        data = GifImagePlugin.getdata(part, offset=box[:2], disposal=1,
                                      duration=10 * _delays_cs(self.k, self.fps), **extra)
        self.f.write(b"".join(data))
        self.k += 1

    def close(self, ok):
        try:
            if ok:
                self.f.write(b";")  # trailer
        finally:
            self.f.close()


class _Mp4Writer:
    """H.264 MP4 through an ffmpeg process reading raw RGBA frames on its stdin."""

    def __init__(self, path, fps, title):
        self.path, self.fps, self.proc = path, fps, None

    def add(self, rgb):
        if self.proc is None:
            h, w = rgb.shape[:2]
            cmd = ["ffmpeg", "-v", "error", "-y", "-f", "rawvideo", "-pix_fmt", "rgba",
                   "-s", f"{w}x{h}", "-r", f"{self.fps:g}", "-i", "-", "-an",
                   "-c:v", "libx264", "-pix_fmt", "yuv420p", "-bitexact",
                   "-metadata", f"comment={MARKER.decode()}", "-f", "mp4", self.path]
            self.proc = subprocess.Popen(cmd, stdin=subprocess.PIPE, stdout=subprocess.DEVNULL,
                                         stderr=subprocess.PIPE)
        try:
            self.proc.stdin.write(np.ascontiguousarray(rgb).tobytes())
        except BrokenPipeError:
            self.close(ok=False)

    def close(self, ok):
        if self.proc is None:
            return
        self.proc.stdin.close()
        err = self.proc.stderr.read().decode(errors="replace").strip()
        code = self.proc.wait()
        self.proc = None
        if code != 0:
            raise OutputError(f"ffmpeg failed (exit {code}): "
                              f"{(err.splitlines() or ['no message'])[-1]}")


# matplotlib's player draws its buttons with Font Awesome icons from a CDN: offline (the file
# must be self-contained) they are blank, so the link goes and each icon becomes a character
_ICONS = {"fa fa-play fa-flip-horizontal": "&#9664;", "fa fa-minus": "&minus;",
          "fa fa-fast-backward": "&#8676;", "fa fa-step-backward": "&#9666;",
          "fa fa-pause": "&#8214;", "fa fa-play": "&#9654;", "fa fa-step-forward": "&#9656;",
          "fa fa-fast-forward": "&#8677;", "fa fa-plus": "+"}


def _offline(template):
    """``template`` without external resources: no stylesheet link, icons as characters."""
    import re
    template = re.sub(r"<link[^>]*font-awesome[^>]*>", "", template, flags=re.S)
    for cls, char in _ICONS.items():
        template = template.replace(f'<i class="{cls}"></i>', char)
    return template


class _HtmlWriter:
    """One self-contained HTML file: matplotlib's JavaScript animation player with every
    frame embedded as a base64 PNG (the player of ``Animation.to_jshtml``), written with a
    fixed element id so that the same frames give the same bytes."""

    def __init__(self, path, fps, title):
        from matplotlib._animation_data import DISPLAY_TEMPLATE, JS_INCLUDE, STYLE_INCLUDE
        self.f, self.fps, self.k, self.palette = open(path, "w"), fps, 0, None
        head, _, self.tail = DISPLAY_TEMPLATE.partition("{fill_frames}")
        self.head, self.js = _offline(head), _offline(JS_INCLUDE) + STYLE_INCLUDE
        title = html.escape(title)
        self.f.write(f"<!DOCTYPE html>\n<!-- {MARKER.decode()} -->\n<html><head>"
                     f"<meta charset=\"utf-8\"><title>{title}</title></head><body>\n")
        self.f.write(f"<p style=\"font-family:sans-serif\">{title}</p>\n")
        self.f.write(self.js)
        self.body = io.StringIO()  # the player's head needs the frame count: frames go last

    def add(self, rgb):
        from PIL import Image
        keys = _pixels(rgb)
        if self.palette is None:
            self.palette = _Palette(rgb)
            self.idx = self.palette.of_keys(keys)
        else:  # only the pixels that changed are mapped again
            changed = keys != self.keys
            self.idx = self.idx.copy()
            self.idx[changed] = self.palette.of_keys(keys[changed])
        self.keys = keys
        im = Image.fromarray(self.idx, "P")
        im.putpalette(self.palette.entries())
        buf = io.BytesIO()
        im.save(buf, format="PNG", optimize=False)
        data = base64.b64encode(buf.getvalue()).decode()
        self.body.write(f'  frames[{self.k}] = "data:image/png;base64,{data}"\n')
        self.k += 1

    def close(self, ok):
        try:
            if ok:
                fields = dict(id="agv_cosim_animation", Nframes=self.k,
                              interval=int(round(1000 / self.fps)), once_checked="",
                              loop_checked="checked", reflect_checked="")
                self.f.write(self.head.format(**fields))
                self.f.write("\n" + self.body.getvalue())
                self.f.write(self.tail.format(**fields))
                self.f.write("\n</body></html>\n")
        finally:
            self.f.close()
