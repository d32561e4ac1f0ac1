"""The figure of an animation (:mod:`orchestrator.outputs.animate`) and its frames, by blitting.

Everything that does not move (the reference path, axes, the guidance-error curves, titles)
is drawn once into the Agg canvas and kept as a pixel background; a frame restores that
background and draws only the moving artists (the vehicles, the path travelled so far, the
points, the cursor, the texts) with ``draw_artist``. No artist is created after the
first frame. matplotlib's object API only: a ``Figure`` on its own Agg canvas, no pyplot,
no backend selection.

:class:`Scene` keeps its moving artists by name (``scene.vehicles[j]["axle"]`` ...), so a
test reads what frame k drew from the artists' data.
"""

import numpy as np

from orchestrator.outputs.metrics import STARTUP
from orchestrator.outputs.plots import REF

COLOURS = ("C0", "C3", "C2", "C1", "C4", "C5")
TRAIL_POINTS = 4000  # at most this many points of a travelled path (evenly thinned rows)
LINE_PX = 14  # pixels per status line at the top
CAMERA_TRAIL = 2.0  # [s] of the controlled point's recent path in the camera panel


def vehicle_lines(drive, body, g):
    """The line data [m] of one pose, ``drive`` = ``(x_h, y_h, phi_h)`` of the drive unit and
    ``body`` = ``(x_b, y_b, phi_b)`` of the body, with geometry ``g``: ``axle`` (2 points, track L_h,
    centred on the drive unit), ``wheels`` (the two drive wheels, 2 R_h long along phi_h,
    NaN-separated), ``body`` (rear axle to hitch: L_b along phi_b), ``rear_axle`` and
    ``rear_wheels`` (the body's, track L_h, wheels 2 R_b). Each value is ``(xs, ys)``."""
    (x_h, y_h, phi_h), (x_b, y_b, phi_b) = drive, body
    ch, sh, cb, sb = np.cos(phi_h), np.sin(phi_h), np.cos(phi_b), np.sin(phi_b)
    half = g.L_h / 2

    def axle(x, y, c, s, r):
        left, right = (x - half * s, y + half * c), (x + half * s, y - half * c)
        wheels = ([left[0] - r * c, left[0] + r * c, np.nan, right[0] - r * c, right[0] + r * c],
                  [left[1] - r * s, left[1] + r * s, np.nan, right[1] - r * s, right[1] + r * s])
        return ([left[0], right[0]], [left[1], right[1]]), wheels
    du_axle, du_wheels = axle(x_h, y_h, ch, sh, g.R_h)
    rear_axle, rear_wheels = axle(x_b, y_b, cb, sb, g.R_b)
    body = ([x_b, x_b + g.L_b * cb], [y_b, y_b + g.L_b * sb])
    return {"axle": du_axle, "wheels": du_wheels, "body": body, "rear_axle": rear_axle,
            "rear_wheels": rear_wheels}


def _thin(n, limit=TRAIL_POINTS):
    return max(1, -(-n // limit))


class Scene:
    """The figure of ``tracks`` under ``plan`` with its moving artists.

    Parameters
    ----------
    tracks : list of Track
    plan : FramePlan
    follow : float, optional
        Half-width [m] of a camera panel centred on the first track's controlled point.
    layout : str
        ``overlay`` or ``side``.
    dpi : int
    """

    def __init__(self, tracks, plan, follow=None, layout="overlay", dpi=80):
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure
        self.tracks, self.plan, self.follow = tracks, plan, follow
        n_path = len(tracks) if layout == "side" else 1
        ncols = n_path + (1 if follow else 0)
        w_px, h_px = max(640, 320 * ncols), 480
        self.fig = Figure(figsize=(w_px / dpi, h_px / dpi), dpi=dpi)
        self.canvas = FigureCanvasAgg(self.fig)
        top = 1 - (LINE_PX * len(tracks) + 30) / h_px  # room for the clock and status lines
        gs = self.fig.add_gridspec(2, ncols, height_ratios=(2.6, 1), left=0.07, right=0.98,
                                   bottom=0.09, top=top, hspace=0.3, wspace=0.25)
        self.path_axes = [self.fig.add_subplot(gs[0, i]) for i in range(n_path)]
        self.camera = self.fig.add_subplot(gs[0, n_path]) if follow else None
        self.err_ax = self.fig.add_subplot(gs[1, :])
        self.moving, self.vehicles, self.points, self.trails = [], [], [], []
        self._static()
        self._artists()

    # ------------------------------------------------------------------ static
    def _axes_of(self, j):
        return self.path_axes[j if len(self.path_axes) > 1 else 0]

    def _static(self):
        for j, ax in enumerate(self.path_axes):
            shown = self.tracks if len(self.path_axes) == 1 else [self.tracks[j]]
            ref = shown[0]
            ax.plot(ref["planner.x_d"], ref["planner.y_d"], **{**REF, "lw": 3.0})
            xs = np.concatenate([np.r_[tr["planner.x_d"], tr["plant.x_h"], tr["plant.x_b"]]
                                 for tr in shown])
            ys = np.concatenate([np.r_[tr["planner.y_d"], tr["plant.y_h"], tr["plant.y_b"]]
                                 for tr in shown])
            pad = 0.1 + max(tr.geometry.L_h for tr in shown)
            ax.set_xlim(np.nanmin(xs) - pad, np.nanmax(xs) + pad)
            ax.set_ylim(np.nanmin(ys) - pad, np.nanmax(ys) + pad)
            ax.set_aspect("equal", adjustable="box")
            ax.set(xlabel="x [m]", ylabel="y [m]" if j == 0 else None)
            ax.tick_params(labelsize=7)
            ax.xaxis.label.set_size(8)
            ax.yaxis.label.set_size(8)
            if len(self.path_axes) > 1:
                ax.set_title(shown[0].label, fontsize=9, color=COLOURS[j % len(COLOURS)])
        if self.camera is not None:
            w = 1000 * self.follow
            cam = self.camera
            cam.set_xlim(-w, w)
            cam.set_ylim(-w, w)
            cam.set_aspect("equal", adjustable="box")
            cam.set_title(f"camera on {self.tracks[0].label}'s controlled point", fontsize=8)
            cam.set(xlabel="x - x_p [mm]")
            cam.tick_params(labelsize=7)
            cam.xaxis.label.set_size(8)
        ax = self.err_ax
        t0, t1 = self.plan.times[0], self.plan.times[-1]
        late_peak = early_peak = 0.0
        for j, tr in enumerate(self.tracks):
            t, e = tr["time"], 1000 * tr["planner.e_gui"]
            stride = _thin(len(t), 8000)
            ax.plot(t[::stride], e[::stride], color=COLOURS[j % len(COLOURS)], lw=0.8,
                    label=tr.label)
            shown = (t >= t0) & (t <= t1)
            late = shown & (t > STARTUP)  # the error panel's scale: the tracking after the
            if np.any(late):              # start-up (as in the run's plots), in the window
                late_peak = max(late_peak, float(np.nanmax(np.abs(e[late]))))
            if np.any(shown):
                early_peak = max(early_peak, float(np.nanmax(np.abs(e[shown]))))
        top = late_peak or early_peak
        if top > 0:
            ax.set_ylim(-1.2 * top, 1.2 * top)
            if early_peak > 1.2 * top:
                ax.text(0.005, 0.95, f"start-up (t < {STARTUP:g} s) clipped: peak "
                        f"{early_peak:.3g} mm", transform=ax.transAxes, va="top", fontsize=7)
        ax.set_xlim(self.plan.times[0], max(self.plan.times[-1], self.plan.times[0] + 1e-3))
        ax.axhline(0, color="k", lw=0.4)
        ax.set(xlabel="time [s]", ylabel="guidance error [mm]")
        ax.tick_params(labelsize=7)
        ax.xaxis.label.set_size(8)
        ax.yaxis.label.set_size(8)
        ax.legend(fontsize=7, loc="lower right", ncols=min(3, len(self.tracks)))

    # ------------------------------------------------------------------ moving
    def _add(self, artist):
        artist.set_animated(True)
        self.moving.append(artist)
        return artist

    def _artists(self):
        for j, tr in enumerate(self.tracks):
            ax, col = self._axes_of(j), COLOURS[j % len(COLOURS)]
            trail = ax.plot([], [], color=col, lw=1.0, zorder=3, animated=True)[0]
            self.trails.append(trail)  # drawn into the background as it grows
            v = {"body": self._add(ax.plot([], [], color=col, lw=5, alpha=0.45,
                                           solid_capstyle="butt", zorder=4)[0]),
                 "axles": self._add(ax.plot([], [], color=col, lw=1.5, zorder=5)[0]),
                 "wheels": self._add(ax.plot([], [], color="k", lw=3.5, solid_capstyle="butt",
                                             zorder=6)[0])}
            p = {"hd": self._add(ax.plot([], [], "x", color="k", ms=6, mew=1.5, zorder=8)[0]),
                 "point": self._add(ax.plot([], [], "o", color=col, ms=4, zorder=9)[0])}
            if tr.look_ahead:
                p["look_ahead"] = self._add(ax.plot([], [], "^", color=col, ms=5, mfc="none",
                                                    zorder=9)[0])
            p["cursor"] = self._add(self.err_ax.plot([], [], "o", color=col, ms=4, zorder=5)[0])
            self.vehicles.append(v)
            self.points.append(p)
        self.cursor = self._add(self.err_ax.axvline(self.plan.times[0], color="k", lw=0.8))
        self.ended = [self._add(ax.text(0.02, 0.02 + 0.06 * j, "", transform=ax.transAxes,
                                        fontsize=8, color=COLOURS[j % len(COLOURS)]))
                      for j, ax in ((j, self._axes_of(j)) for j in range(len(self.tracks)))]
        clock = GlyphLine(self.fig.dpi, 11, "k", bold=True, x=10, y=5)
        right = clock.x + clock.width(len(self._clock(self.plan.times[-1])) + 2)
        self.texts = [clock] + [GlyphLine(self.fig.dpi, 8, COLOURS[j % len(COLOURS)], x=right,
                                          y=6 + LINE_PX * j) for j in range(len(self.tracks))]
        if self.camera is not None:
            cam = self.camera
            self.cam_ref = self._add(cam.plot([], [], **{**REF, "lw": 2.5})[0])
            self.cam = []
            for j, tr in enumerate(self.tracks):
                col = COLOURS[j % len(COLOURS)]
                self.cam.append({
                    "trail": self._add(cam.plot([], [], color=col, lw=1.0)[0]),
                    "nose": self._add(cam.plot([], [], color=col, lw=1.5)[0]),
                    "hd": self._add(cam.plot([], [], "x", color="k", ms=7, mew=1.5)[0]),
                    "point": self._add(cam.plot([], [], "o", color=col, ms=5)[0])})

    def _clock(self, t):
        return f"t = {t:6.2f} s" + (f" (x{self.plan.speed:g})" if self.plan.speed != 1 else "")

    def update(self, k):
        """Set every moving artist and text line to frame ``k``; return the artists."""
        t = self.plan.times[k]
        self.texts[0].text = self._clock(t)
        self.cursor.set_xdata([t, t])
        for j, tr in enumerate(self.tracks):
            i = int(self.plan.rows[j][k])
            c = tr.columns
            lines = vehicle_lines((c["plant.x_h"][i], c["plant.y_h"][i], c["plant.phi_h"][i]),
                                  (c["plant.x_b"][i], c["plant.y_b"][i], c["plant.phi_b"][i]),
                                  tr.geometry)
            v = self.vehicles[j]
            v["body"].set_data(*lines["body"])
            for name, parts in (("axles", ("axle", "rear_axle")),
                                ("wheels", ("wheels", "rear_wheels"))):
                (ax_, ay_), (bx, by) = (lines[n] for n in parts)
                v[name].set_data(np.r_[ax_, np.nan, bx], np.r_[ay_, np.nan, by])
            px, py = tr.controlled_point(i)
            p = self.points[j]
            p["point"].set_data([px], [py])
            p["hd"].set_data([c["planner.x_d"][i]], [c["planner.y_d"][i]])
            if "look_ahead" in p:
                p["look_ahead"].set_data([c["tracker.x_la"][i]], [c["tracker.y_la"][i]])
            e = 1000 * c["planner.e_gui"][i]
            p["cursor"].set_data([c["time"][i]], [e])
            ended = i == len(c["time"]) - 1 and tr.reason != "finished"
            self.ended[j].set_text(f"{tr.label}: {tr.reason} at {c['time'][i]:g} s" if ended
                                   else "")
            self.texts[j + 1].text = (f"{tr.label}: V {c['plant.V_h'][i]:4.2f} m/s  gamma "
                                      f"{np.degrees(c['plant.gamma'][i]):7.1f} deg  e_gui "
                                      f"{e:+7.2f} mm")
        if self.camera is not None:
            self._update_camera(k)
        return self.moving

    def _update_camera(self, k):
        first = self.tracks[0]
        cx, cy = first.controlled_point(int(self.plan.rows[0][k]))
        reach = 2.0 * self.follow

        def near(x, y):
            out = (np.abs(x - cx) > reach) | (np.abs(y - cy) > reach)
            return np.where(out, np.nan, 1000 * (x - cx)), np.where(out, np.nan, 1000 * (y - cy))
        self.cam_ref.set_data(*near(first["planner.x_d"], first["planner.y_d"]))
        for j, tr in enumerate(self.tracks):
            i = int(self.plan.rows[j][k])
            c, a = tr.columns, self.cam[j]
            t = c["time"]
            lo = int(np.searchsorted(t, t[i] - CAMERA_TRAIL))
            a["trail"].set_data(*near(*tr.controlled_point(slice(lo, i + 1))))
            px, py = tr.controlled_point(i)
            ox, oy = ((c["plant.x_b"][i], c["plant.y_b"][i]) if tr.geometry.on_body
                      else (c["plant.x_h"][i], c["plant.y_h"][i]))
            # the heading: from the axle carrying the point to the point (clipped by the axes)
            a["nose"].set_data([1000 * (ox - cx), 1000 * (px - cx)],
                               [1000 * (oy - cy), 1000 * (py - cy)])
            a["point"].set_data([1000 * (px - cx)], [1000 * (py - cy)])
            a["hd"].set_data([1000 * (c["planner.x_d"][i] - cx)],
                             [1000 * (c["planner.y_d"][i] - cy)])

    # ------------------------------------------------------------------ frames
    def _grow_trails(self, k, drawn):
        """Draw each travelled path from its last drawn row to frame k's row into the
        background (the path only grows: it is never redrawn whole)."""
        for j, tr in enumerate(self.tracks):
            i = int(self.plan.rows[j][k])
            if i > drawn[j] or k == 0:
                lo = drawn[j] if k else 0
                stride = _thin(len(tr["time"]))
                x, y = tr["plant.x_h"], tr["plant.y_h"]
                self.trails[j].set_data(np.r_[x[lo:i:stride], x[i]], np.r_[y[lo:i:stride], y[i]])
                self.fig.draw_artist(self.trails[j])
                drawn[j] = i

    def frames(self):
        """Yield every frame of the plan as an ``H x W x 4`` uint8 RGBA array (a copy of the
        canvas with the text lines pasted in)."""
        self.canvas.draw()  # the animated artists are left out: this is the background
        background = self.canvas.copy_from_bbox(self.fig.bbox)
        drawn = [0] * len(self.tracks)
        for k in range(self.plan.count):
            self.canvas.restore_region(background)
            self._grow_trails(k, drawn)
            background = self.canvas.copy_from_bbox(self.fig.bbox)
            for artist in self.update(k):
                self.fig.draw_artist(artist)
            frame = np.array(self.canvas.buffer_rgba())
            for line in self.texts:
                line.paste(frame)
            yield frame


class GlyphLine:
    """A line of text that changes every frame, pasted from character cells rendered once
    (FreeType per frame costs more than all the lines of a frame together).

    ``x, y``: its top-left pixel in the frame; ``text``: what the next :meth:`paste`
    writes (printable ASCII; anything else shows as ``?``)."""

    _atlases = {}

    def __init__(self, dpi, size, colour, x, y, bold=False):
        self.x, self.y, self.text = x, y, ""
        key = (dpi, size, colour, bold)
        if key not in self._atlases:
            self._atlases[key] = _atlas(dpi, size, colour, bold)
        self.cells = self._atlases[key]

    def width(self, n):
        """Pixels of ``n`` characters."""
        return n * self.cells["?"].shape[1]

    def paste(self, frame):
        h, w = self.cells["?"].shape[:2]
        y1 = min(frame.shape[0], self.y + h)
        for n, ch in enumerate(self.text):
            x0 = self.x + n * w
            if x0 + w > frame.shape[1]:
                break
            frame[self.y:y1, x0:x0 + w] = self.cells.get(ch, self.cells["?"])[:y1 - self.y]


def _atlas(dpi, size, colour, bold):
    """{character: RGBA cell} of the printable ASCII characters in DejaVu Sans Mono on white."""
    import math

    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure
    from matplotlib.transforms import IdentityTransform
    chars = [chr(c) for c in range(32, 127)]
    px = size * dpi / 72
    w, h = math.ceil(0.61 * px), math.ceil(1.35 * px)
    fig = Figure(figsize=(w * len(chars) / dpi, h / dpi), dpi=dpi, facecolor="white")
    canvas = FigureCanvasAgg(fig)
    for n, ch in enumerate(chars):
        fig.text(n * w, 0.3 * px, ch, transform=IdentityTransform(), family="DejaVu Sans Mono",
                 size=size, color=colour, weight="bold" if bold else "normal")
    canvas.draw()
    img = np.array(canvas.buffer_rgba())
    return {ch: img[:, n * w:(n + 1) * w].copy() for n, ch in enumerate(chars)}
