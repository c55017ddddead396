"""Tracking the foam's contour with two snakes (SPEC section 3, Eqn. 2).

The inner snake follows the edge between foam and mounting plate (the reference), the
outer snake the foam's free contour; points are about 3 mm apart along the rod. Each
outer point searches a 1-D line from its inner reference point along the image
direction of the deformation vector d(s) (the E_c constraint), scoring each candidate

    E(xi) = -min(G(xi), e_bar) / e_bar                         (E_e, edges, capped)
          + w_j * min(1, (1 / e_bar) * sum of G from p_rk to xi / edge)   (E_j, jumps)
          + w_f * E_f(xi)                                         (the path is foam)
          + w_t * min(1, |xi - xi_last| / scale)         (the last frame, a prior)

and the whole snake is then chosen at once (the paper's E_s, smoothness, as dynamic
programming along the rod): each step between neighbouring points costs
min(w_step * step, cap), so an isolated jump never pays and a contact's flank does.
G is the colour-gradient magnitude of the blurred image along the line, e_bar the mean
edge strength over the snake; E_j is scaled by the integral of one full edge.
E_f carries the paper's "no edges inside the foam" over to colour: the mean colour
distance, from the foam's colour read just outside the inner edge, of the samples on
the path to the candidate; an object of nearly the foam's colour has weak edges but
still fills much of a path that runs past the true contour. Edges inside the foam
(highlights, pores, a shadow's border on a foam with a hue of its own) are taken out
of G before the scoring.
Two things the camera shows that are not the foam's outline are read for what they
are: a rounded top edge darker than both the foam and the floor has two borders, and a
point flipping to its other one reads idle; an object off the camera's axis hides the
far flank of its own dent behind its wall, and that flank is taken from the other one.
Only samples on these lines are read from the frame, never the whole image. The rough
rod position comes from the camera and foam files alone
(:mod:`robot_app.perception.camera`, :mod:`robot_app.perception.foam`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import cv2
import numpy as np

from robot_app.calibfile import CalibrationError
from robot_app.perception.camera import Camera, camera_centre, check_geometry
from robot_app.perception.foam import Contact, Foam, changed_contact, contacts, true_runs

#: a sample this many times brighter than the foam's colour on its line, or darker by
#: the same factor, is a highlight or a pore (when foam follows it)
HIGHLIGHT_GAIN = 1.3
#: the foam's colour per point: the running median of this many points' readings
REF_POINTS = 7
#: a sample within this share of the foam's brightness (and of its colour) is foam
FOAM_LEVEL_TOL = 0.15
#: a foam whose colour is this far (gray levels of chromaticity) from a gray has a hue
#: of its own, which a shadow does not change
SHADING_MIN_CHROMA = 20.0
#: ... judged this far (px) either side of an edge
SHADING_REACH_PX = 2.0
#: ... and within this share of E_f's colour scale of the foam's own hue
SHADING_HUE_SHARE = 0.5
#: the per-point noise of delta taken as this many times the snake's robust scatter
ROUGHNESS_TO_NOISE = 1.0
#: lines per snake spacing along a contact's outline (its detail)
DENSE_STEPS = 3
#: states per snake point in the chain's dynamic programming: its best edges
CHAIN_CANDIDATES = 12
#: the cost of a pad state in the chain (a line with fewer edges than states)
PAD_COST = 1e3
#: added to a ripple's cost when states are chosen: after every edge, before any pad
NOISE_RANK = 1e2
#: the chain's candidates: equal costs ranked by their sample, this much per sample
TIE_STEP = 1e-11
#: spacing (px) of the samples of each search line's foam-plane table
LINE_TABLE_PX = 1.0
#: a foam's rounded top edge can show two borders on the idle frame, its flat top's
#: and its silhouette: an edge this close (m) to the idle one, a distinct one...
RIM_REACH_M = 0.002
RIM_MIN_PX = 1.5
#: ... and as good within this much of the snake's score (a unit: one full edge) is
#: the idle rod's other border
RIM_MARGIN = 1.0
#: a point within this (px) of its other border reads idle, when it is one of at most
#: ``RIM_RUN`` such points in a row with idle points (|delta| <= 3 noise) either side
RIM_TOL_PX = 1.0
RIM_RUN = 4
#: the least share of a rod's two-border points whose line is dark (or light) alike
#: that makes it the rod's rim
RIM_AGREE = 0.8
#: on every frame the rim's brightness against the top's is its idle one, within this
#: share of its idle depth (1 less that ratio): a darker line beside a pressed object
#: is its shadow or its own edge, not the rim
RIM_CONTRAST_TOL = 0.5
#: the fewest snake points in view that a tracker starts on
MIN_SEEN = 3
#: the fewest points in a row behind an object's wall that are its hidden flank
HIDDEN_RUN = 2
#: a contact's top, whose centre its hidden flank is mirrored about: where it is deeper
#: than this share of its deepest point
TOP_SHARE = 0.8


@dataclass(frozen=True)
class SnakeParams:
    """Tracker parameters; lengths in m unless marked px."""

    spacing_m: float = 0.003          # snake points along the rod
    step_px: float = 1.0              # sampling step along a search line (px)
    inner_search_px: float = 30.0     # first inner point's search around the model, each way
    inner_track_px: float = 6.0       # per-frame inner search (camera shake), each way
    outer_margin_m: float = 0.004     # search beyond the idle outer edge
    min_width_frac: float = 0.08      # the foam never gets thinner than this
    blur_px: float = 1.0              # spacing of the parallel lines (blur across, px)
    w_step: float = 250.0             # a step between neighbouring points: cost per m
    step_cap: float = 1.5             # ... up to this (a real edge of a contact's flank)
    w_time: float = 0.3               # the last frame's snake as a prior: its weight
    time_scale_m: float = 0.003       # ... reached this far from where a point was
    w_jump: float = 0.8
    w_foam: float = 1.5               # E_f: the path to a candidate must look like foam
    weak_edge: float = 0.5            # an edge below this fraction of e_bar is weak
    drag_px: float = 4.0              # a weak point this far off its neighbours is dragged
    foam_ref_px: float = 5.0          # where the foam's colour is read, past the inner edge
    foam_colour_scale: float = 8.0    # chromaticity distance (gray levels) that is unlike
    noise_m: float = 7e-5             # per-point noise of delta (SPEC: 70 um)
    zero_frames: int = 30             # idle frames averaged into the zero of delta


@dataclass(frozen=True)
class Detail:
    """A contact's outline, finer than the snake: arc length s (m), deformation (m),
    contour points on the foam plane (n, 2) m, the rod's normals there."""

    s_m: np.ndarray
    delta_m: np.ndarray
    contour_m: np.ndarray
    normals: np.ndarray


@dataclass
class Measurement:
    """What one frame says about the foam: per snake point the arc length s (m), the
    deformation delta (m), the outer and inner image points (px); the contacts with
    their forces; the inner snake's mean shift from idle (px)."""

    s_m: np.ndarray
    delta_m: np.ndarray
    outer_px: np.ndarray
    inner_px: np.ndarray
    contacts: list[Contact]
    inner_shift_px: float
    edge_strength: float
    contour_m: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))
    #: stretches of the rod [s1, s2] (m) the camera does not see: never read as contact
    unseen: list[tuple[float, float]] = field(default_factory=list)
    #: stretches [s1, s2] (m) of a contact's far flank hidden behind the object's own
    #: wall (:meth:`FoamTracker._hidden_flanks`): their deformation is taken from the
    #: contact's other flank, never deeper than the wall's outline
    hidden: list[tuple[float, float]] = field(default_factory=list)
    #: per contact, its outline at a finer spacing (:meth:`FoamTracker._dense`), when
    #: :meth:`FoamTracker.track` was asked for it
    detail: list[Detail] = field(default_factory=list)


class FoamTracker:
    """Initialise on the idle rod with :meth:`initialise`, then :meth:`track` frames."""

    def __init__(self, camera: Camera, foam: Foam, params: SnakeParams | None = None) -> None:
        self.cam = camera
        self.foam = foam
        self.p = params or SnakeParams()
        ends = foam.samples(foam.length_m / 4)
        rod_in, rod_n = foam.inner_curve(ends)
        check_geometry(camera, np.vstack([rod_in, rod_in + foam.width_m * rod_n]),
                       camera.source)
        self.s = foam.samples(self.p.spacing_m)
        inner, normal = foam.inner_curve(self.s)
        self.normals = normal
        self._inner_model = inner
        a = camera.plane_to_pixel(inner)
        b = camera.plane_to_pixel(inner + foam.width_m * normal)
        self.width_model_px = np.linalg.norm(b - a, axis=1)
        self.out_dir = (b - a) / self.width_model_px[:, None]       # inner -> outer, px
        self.across = np.stack([-self.out_dir[:, 1], self.out_dir[:, 0]], axis=1)
        self.m_per_px = foam.width_m / self.width_model_px     # along each line, about
        # the time prior's scale per line: a pixel's move in units of time_scale_m
        self._time_gain = (self.m_per_px / self.p.time_scale_m).astype(np.float32)[:, None]
        self.inner_model_px = a
        # the idle outline's bearings from the camera's foot point on the foam plane,
        # and which way they turn along the rod: what an object's wall can hide
        self._foot = camera_centre(camera)[:2]
        idle_out = inner + foam.width_m * normal - self._foot
        self._sweep = np.sign(np.gradient(np.arctan2(idle_out[:, 1], idle_out[:, 0])))
        self.inner_idle: np.ndarray | None = None
        self.t_idle: np.ndarray | None = None       # idle outer offset along out_dir (px)
        self.t: np.ndarray | None = None
        self.width_idle_m: np.ndarray | None = None
        self.e_bar = 1.0
        self.frame_size: tuple[int, int] | None = None
        self.seen = np.ones(len(self.s), bool)      # points whose search lines are in view
        self._linked: np.ndarray | None = None
        self.unseen: list[tuple[float, float]] = []
        self.roughness_m = 0.0          # the snake's point-to-point scatter (m), smoothed
        self.t_other: np.ndarray | None = None  # the idle rod's other border (px), or NaN
        self.rim_gap_px: np.ndarray | None = None   # the idle rim's width (px), or NaN
        self._rim_sign = np.zeros(len(self.s))  # its outer border's step (-1, 1), 0: none
        self._rim_idx = np.zeros(0, np.int64)   # the points in view with a rim
        self._rim_contrast = np.zeros(0)        # per such point: rim / top brightness
        self.outline_noise_m = self.p.noise_m   # the idle outline's point scatter (m)
        self._offset_cache: dict[tuple, np.ndarray] = {}
        self._mean_weights: dict[int, np.ndarray] = {}

    # --- sampling -----------------------------------------------------------------

    def _offsets(self, t: np.ndarray) -> np.ndarray:
        """Sample offsets (2, K, 3, J) float32 of three parallel lines, cached per grid."""
        key = (float(t[0]), float(t[-1]), len(t))
        got = self._offset_cache.get(key)
        if got is None:
            got = self._line_offsets(t, self.out_dir, self.across)
            self._offset_cache[key] = got
        return got

    def _line_offsets(self, t: np.ndarray, along: np.ndarray, across: np.ndarray
                      ) -> np.ndarray:
        """Sample offsets (2, K, 3, J) float32 (px; x then y) at ``t`` along unit vectors
        ``along`` (K, 2), on three lines ``blur_px`` apart ``across``."""
        side = np.array([-1.0, 0.0, 1.0]) * self.p.blur_px
        return (t[None, None, None, :] * along.T[:, :, None, None]
                + side[None, None, :, None] * across.T[:, :, None, None]).astype(np.float32)

    def _profiles(self, img: np.ndarray, origins: np.ndarray, t: np.ndarray,
                  colours: bool = False, dirs: np.ndarray | None = None):
        """Edge strength G (K, J) along lines origins + t * out_dir (or ``dirs``, unit
        vectors (K, 2) px): colour samples from three parallel lines weighted 1-2-1
        (blur across), then the derivative of a binomial smoothing along the line (blur
        along), as a colour-gradient norm. With ``colours``, also the lines' colours
        (C, K, J), a plane per channel."""
        offs = self._offsets(t) if dirs is None else self._line_offsets(
            t, dirs, np.stack([-dirs[:, 1], dirs[:, 0]], axis=1))
        _, k, _, j = offs.shape
        maps = offs + origins.T.astype(np.float32)[:, :, None, None]
        mx, my = maps[0].reshape(k * 3, j), maps[1].reshape(k * 3, j)
        vals = cv2.remap(img, mx, my, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
        # the three lines weighted 1-2-1, exact in 16 bits, then a plane per channel:
        # every step below runs along contiguous lines
        v = vals.reshape((k, 3) + vals.shape[1:]).astype(np.int16)
        line = v[:, 0] + 2 * v[:, 1] + v[:, 2]
        line = line[None] if line.ndim == 2 else np.ascontiguousarray(np.moveaxis(line, 2, 0))
        # binomial smoothing [1 4 6 4 1] along the line, then a central difference: one
        # 7-tap filter, none at the lines' three end samples
        d = cv2.filter2D(line.reshape(-1, j), cv2.CV_32F, _SMOOTH_DIFF_ROW, anchor=(3, 0),
                         borderType=cv2.BORDER_CONSTANT).reshape(line.shape)
        d[..., :3] = 0.0
        d[..., -3:] = 0.0
        # kernel gain: 4 (across) * 16 (smoothing) * 2 samples (difference)
        np.square(d, out=d)
        g = np.sqrt(d.sum(axis=0)) * (1.0 / (128.0 * self.p.step_px))
        return (g, np.multiply(line, 0.25, dtype=np.float32)) if colours else g

    def _edge_search(self, img: np.ndarray, origins: np.ndarray, lo: float, hi: float
                     ) -> tuple[np.ndarray, np.ndarray]:
        """Strongest edge offset per line within [lo, hi] px (sub-pixel), and its G."""
        t = np.arange(lo, hi + 1e-9, self.p.step_px)
        g = self._profiles(img, origins, t)
        j = np.clip(np.argmax(g[:, 1:-1], axis=1) + 1, 1, len(t) - 2)
        return _refine(t, g, j), g[np.arange(len(j)), j]

    # --- initialisation and tracking ---------------------------------------------

    def initialise(self, idle: np.ndarray) -> None:
        """Find both snakes on a frame of the idle rod; its outer snake is delta = 0.

        Later frames without contact refine that zero (``zero_frames``)."""
        self.frame_size = (idle.shape[1], idle.shape[0])
        self._find_unseen()
        if self.seen.sum() < MIN_SEEN:
            raise CalibrationError(
                f"{self.cam.source}: the rod is not in the {idle.shape[1]}x{idle.shape[0]} "
                f"frame: {int(self.seen.sum())} of its {len(self.s)} points are in view, at "
                f"least {MIN_SEEN} must be (check foam_origin_m and foam_rotation, or the "
                f"camera's mounting)")
        off = self._snap_inner(idle)
        self.inner_idle = self.inner_model_px + off[:, None] * self.out_dir
        # outer: pushed outwards from just beyond the inner edge to the stable outer edge
        lo = 0.5 * float(self.width_model_px.min())
        hi = float(self.width_model_px.max()) * (1 + self.p.outer_margin_m / self.foam.width_m)
        # the edges' strength from the strongest edge on each line, then the same snake
        # as on every frame, from the model's idle width (its edges inside the foam,
        # shading and pores, are not the rod's)
        _, g = self._edge_search(idle, self.inner_idle, lo, hi)
        self.e_bar = float(np.mean(g))
        self.t_idle = self.width_model_px.copy()
        self.t = self.t_idle.copy()
        t_out, g, j, cost, tt, bright = self._outer(idle, self.inner_idle)
        other, j_other = self._other_border(t_out, g, j, cost, tt)
        # a dark (or light) line between the foam's top and the floor, its two borders
        # stepping opposite ways, is the rod's rim: its outer border is the foam's
        # silhouette, its inner one an edge inside the foam, and an object pressing in
        # merges the two steps into one between them. Its centre line is the outline
        # that stays the same whichever border a frame finds.
        sign_other = _polarity(bright, j_other)
        sign_idle = _polarity(bright, j)
        rim = np.isfinite(other) & (sign_other == -sign_idle) & (sign_other != 0.0)
        # which way the brightness steps, outwards, at the rim's outer border: the rod's
        # rim is one line, darker (or lighter) than both sides all along; pairs of
        # edges that step either way are the floor's pattern beside the rod
        sign = np.where(rim, np.where(other > t_out, sign_other, sign_idle), 0.0)
        major = 1.0 if (sign > 0).sum() >= (sign < 0).sum() else -1.0
        if (sign == major).sum() < RIM_AGREE * rim.sum():
            major = 0.0
        rim &= sign == major
        self.rim_gap_px = np.where(rim, np.abs(other - t_out), np.nan)
        self._rim_sign = np.where(rim, sign, 0.0)
        self._rim_idx = np.flatnonzero((self._rim_sign != 0.0) & self.seen)
        self.t_other = np.where(rim, np.nan, other)
        t_out = np.where(rim, 0.5 * (t_out + np.nan_to_num(other)), t_out)
        ii = self._rim_idx
        self._rim_contrast = self._contrast(bright[ii], tt, t_out[ii] - 0.5
                                            * self.rim_gap_px[ii], t_out[ii])
        self.t_idle = t_out
        self.t = t_out.copy()
        self.e_bar = float(np.mean(g[np.arange(len(j)), j]))
        self.roughness_m = _roughness((t_out * self.m_per_px)[self.seen])
        # the outline's own noise, not a contact's depth (which a frame's scatter holds)
        self.outline_noise_m = max(self.p.noise_m, ROUGHNESS_TO_NOISE * self.roughness_m)
        # inner and outer points always lie on the same fixed line through the idle inner
        # point: tabulate that line's foam-plane coordinate once (Eqn. 3 per sample)
        # (a pixel apart: the line's foam-plane image is so nearly straight over a pixel
        # that interpolating in it errs by under a micrometre)
        a = np.arange(-self.p.inner_track_px - 2, hi + 2 + 1e-9, LINE_TABLE_PX)
        uv = self.inner_idle[:, None, :] + a[None, :, None] * self.out_dir[:, None, :]
        xy = self.cam.pixel_to_plane(uv.reshape(-1, 2)).reshape(len(self.s), len(a), 2)
        self._line_a = a
        self._line_m = np.einsum("kjc,kc->kj", xy, self.normals)   # along the normal (m)
        self.width_idle_m = self._width_m(np.zeros(len(self.s)), self.t_idle)
        self.zero_count = 1

    def _other_border(self, t: np.ndarray, g: np.ndarray, j: np.ndarray, cost: np.ndarray,
                      tt: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Per point (K,) the offset (px) of the idle rod's other border, NaN where it
        has none, and its sample: the best-scoring other edge (a local maximum of G,
        not weak) within ``RIM_REACH_M`` of the chosen one and scoring within
        ``RIM_MARGIN`` of it. A foam whose rounded edge is darker than both its top and
        the floor (a gray foam on a gray floor) shows the edge of its top and its
        silhouette about equally; frame noise then picks one or the other."""
        rows = np.arange(len(j))
        gap_px = np.abs(tt[None, :] - t[:, None])
        ok = (_peaks(g) & (gap_px >= RIM_MIN_PX)
              & (gap_px * self.m_per_px[:, None] <= RIM_REACH_M)
              & (g >= self.p.weak_edge * self.e_bar)
              & (cost <= cost[rows, j][:, None] + RIM_MARGIN))
        ok[:, [0, -1]] = False
        best = np.clip(np.argmin(np.where(ok, cost, np.inf), axis=1), 1, len(tt) - 2)
        return np.where(ok.any(axis=1), _refine(tt, g, best), np.nan), best

    def _rim_centre(self, t: np.ndarray, j: np.ndarray, g: np.ndarray, peak: np.ndarray,
                    bright: np.ndarray, tt: np.ndarray) -> None:
        """Move, in place, points (``t`` px) that sit on either border of their rim
        (:meth:`_other_border`) to its centre line, as on the idle rod: where the other
        border, stepping the other way, lies the idle rim's width along the line (within
        half that width, or ``RIM_TOL_PX``). Measured from one border, the rim's width
        would read as a dent (or as a bulge) wherever frame noise picked the other one.
        Where an object presses, the rim's steps merge into one edge with no such
        partner: it stays; where an object darker (lighter) than the rim stands beyond
        it, the outer border steps as the inner one does, and a point on the inner one
        is known by that step the rim's width outwards, none as far inwards, and the
        idle rim's contrast between. ``peak`` marks the local maxima of ``g``."""
        idx = self._rim_idx
        if len(idx) == 0:
            return
        pol = _polarity(bright[idx], j[idx])
        keep = pol != 0.0
        idx, pol, want_c = idx[keep], pol[keep], self._rim_contrast[keep]
        # the outer border's partner lies inwards, the inner one's outwards
        want = t[idx] - pol * self._rim_sign[idx] * self.rim_gap_px[idx]
        gap = self.rim_gap_px[idx]
        reach = np.maximum(RIM_TOL_PX, 0.5 * gap)
        # the strongest edge near there that steps the other way (not the flank of
        # the point's own edge, which may be stronger)
        gi = g[idx]
        ok, tp = self._step_near(want, bright[idx], gi, peak[idx], tt, reach, -pol)
        # beyond the rim an object darker (lighter) than it: the outer border steps as the
        # inner one does. A point on the inner border has that step the rim's width
        # outwards, and none inwards (one on the outer border has the inner one there)
        inner = ~ok & (pol == -self._rim_sign[idx])
        if inner.any():
            k = np.flatnonzero(inner)
            args = (bright[idx[k]], gi[k], peak[idx[k]], tt, reach[k], pol[k])
            beyond, t_beyond = self._step_near(t[idx[k]] + gap[k], *args)
            before, _ = self._step_near(t[idx[k]] - gap[k], *args)
            good = beyond & ~before
            tp[k[good]] = t_beyond[good]
            ok[k[good]] = True
        # and between the two borders the rim's own contrast to the top: a darker line
        # beside a pressed object is its shadow, or its own edge, not the rim
        rim = self._contrast(bright[idx], tt, np.minimum(t[idx], tp), 0.5 * (t[idx] + tp))
        ok &= np.abs(rim - want_c) <= RIM_CONTRAST_TOL * np.abs(1.0 - want_c)
        # from the outer border, the silhouette, sharper than the rounding's shading
        outer = np.where(pol == self._rim_sign[idx], t[idx], tp)
        t[idx[ok]] = (outer - 0.5 * gap)[ok]

    def _contrast(self, bright: np.ndarray, tt: np.ndarray, inner: np.ndarray,
                  centre: np.ndarray) -> np.ndarray:
        """A rim's brightness at ``centre`` (N,) px against the top's just inside its inner
        border at ``inner`` (N,) px (past the smoothing's reach), on rows of ``bright``."""
        top = self._at(bright, tt, inner - 3.0 * self.p.step_px)
        return self._at(bright, tt, centre) / np.maximum(top, 1e-6)

    def _at(self, bright: np.ndarray, tt: np.ndarray, t: np.ndarray) -> np.ndarray:
        """Each row of ``bright`` (N, J) at offset ``t`` (N,) px, the nearest sample."""
        j = np.clip(np.round((t - tt[0]) / self.p.step_px).astype(int), 0, len(tt) - 1)
        return bright[np.arange(len(j)), j]

    def _step_near(self, at: np.ndarray, bright: np.ndarray, g: np.ndarray,
                   peak: np.ndarray, tt: np.ndarray, reach: np.ndarray, pol: np.ndarray
                   ) -> tuple[np.ndarray, np.ndarray]:
        """Per row (N,) of ``g`` (N, J), whether an edge (a local maximum, ``peak``, not
        weak) stepping the way ``pol`` (N,) says lies within ``reach`` (N,) px of
        offset ``at`` (N,) px, and the strongest one's offset (px)."""
        step = self.p.step_px
        r = max(1, int(round(float(reach.max()) / step)))
        jc = np.round((at - tt[0]) / step).astype(int)
        cand = np.clip(jc[:, None] + np.arange(-r, r + 1)[None, :], 1, len(tt) - 2)
        rows = np.arange(len(at))[:, None]
        valid = peak[rows, cand] & (_polarity(bright, cand) == pol[:, None])
        jn = cand[rows[:, 0], np.argmax(np.where(valid, g[rows, cand], -1.0), axis=1)]
        tn = _refine(tt, g, jn)
        found = (valid.any(axis=1) & (g[rows[:, 0], jn] >= self.p.weak_edge * self.e_bar)
                 & (np.abs(tn - at) <= reach))
        return found, tn

    def _on_other_border(self, t: np.ndarray, delta: np.ndarray, noise_m: float
                         ) -> np.ndarray:
        """Points (K,) bool that sit on their idle rod's other border
        (:meth:`_other_border`) in short runs between idle points: they read the rod's
        rim, not a contact (a contact moves its neighbours too)."""
        on = np.abs(t - self.t_other) <= RIM_TOL_PX        # NaN: never
        out = np.zeros(len(t), bool)
        if not on.any():
            return out
        quiet = np.abs(delta) <= 3.0 * noise_m
        n = len(t)
        for a, b in true_runs(on):
            if b - a + 1 <= RIM_RUN and (a == 0 or quiet[a - 1]) \
                    and (b == n - 1 or quiet[b + 1]):
                out[a:b + 1] = True
        return out

    def _hidden_flanks(self, delta: np.ndarray, cts: list[Contact], noise_m: float
                       ) -> tuple[np.ndarray, np.ndarray]:
        """Points (K,) of a contact whose outline the object's own wall hides, and the
        deformation (m) to take there instead. Seen from the camera, the wall standing
        on the contact's outline hides the foam plane beyond it along each line of
        sight: walking out from the contact's deepest point, an outline point whose
        bearing from the camera's foot point has not turned past the bearings already
        swept by the points before it (by ``2 noise_m``), and which lies farther out and
        shallower, is behind the wall (a flank steeper than the line of sight, off the
        camera's axis); ``HIDDEN_RUN`` such points in a row are a hidden flank. The
        camera sees the wall's outline there, which makes the dent read deeper; the
        foam's own outline is at most that deep. It is taken as the contact's mirror
        image about its top's centre (the foam relaxes beside an object alike on either
        side), where the mirror point is seen."""
        hidden = np.zeros(len(delta), bool)
        rel = self._inner_model + (self.foam.width_m - delta)[:, None] * self.normals \
            - self._foot
        # the walk reads single points: plain floats are faster
        x, y = rel[:, 0].tolist(), rel[:, 1].tolist()
        r = np.hypot(rel[:, 0], rel[:, 1]).tolist()
        d = delta.tolist()
        tol = 2.0 * noise_m
        for c in cts:
            p = c.i0 + int(np.argmax(delta[c.i0:c.i1 + 1]))
            for step, end in ((1, c.i1), (-1, c.i0)):
                if p == end:
                    continue
                sweep = float(self._sweep[p + step]) * step
                if sweep == 0.0:            # looking along the rod there: no side
                    continue
                # the wall point that last turned the bearing
                lx, ly, lr, ld = x[p], y[p], r[p], d[p]
                run: list[int] = []
                for k in range(p + step, end + step, step):
                    # how far (m) the point lies past the line of sight over that wall
                    # point, to the side the rod turns
                    past = sweep * (lx * y[k] - ly * x[k]) / max(lr, 1e-9)
                    behind = past <= tol and r[k] > lr and d[k] < ld
                    if behind:
                        run.append(k)
                    if run and (not behind or k == end):
                        # a flank hides whole: one point that has not turned is noise
                        if len(run) >= HIDDEN_RUN:
                            hidden[run] = True
                        run = []
                    if past > tol:
                        lx, ly, lr, ld = x[k], y[k], r[k], d[k]
        hidden &= self.seen
        est = delta.copy()
        n = len(delta)
        hid = hidden.tolist()
        for c in cts:
            own = [k for k in range(c.i0, c.i1 + 1) if hid[k]]
            if not own:
                continue
            seg = delta[c.i0:c.i1 + 1]
            top = np.maximum(seg - TOP_SHARE * seg.max(), 0.0)
            centre = c.i0 + float(np.dot(top, np.arange(len(seg))) / max(top.sum(), 1e-12))
            for k in own:
                m = 2.0 * centre - k
                lo = math.floor(m)
                if 0 <= lo < n - 1 and not (hid[lo] or hid[lo + 1]):
                    f = m - lo
                    est[k] = min(d[k], d[lo] * (1 - f) + d[lo + 1] * f)
        return hidden, est

    def _find_unseen(self) -> None:
        """Mark the points whose search lines (the inner snake's, the outer snake's to
        beyond the idle outer edge, with the parallel lines and the smoothing's reach)
        leave the frame: what lies there the camera does not see."""
        w, h = self.frame_size
        p = self.p
        reach = 3.0 * p.blur_px + 2.0 * p.step_px
        lo = -max(p.inner_search_px, p.inner_track_px) - reach
        hi = float(self.width_model_px.max()) * (1 + p.outer_margin_m / self.foam.width_m) \
            + p.inner_search_px + reach
        ends = [self.inner_model_px + t * self.out_dir + a * self.across
                for t in (lo, hi) for a in (-p.blur_px, p.blur_px)]
        inside = [(e[:, 0] >= 0) & (e[:, 0] <= w - 1) & (e[:, 1] >= 0) & (e[:, 1] <= h - 1)
                  for e in ends]
        self.seen = np.logical_and.reduce(inside)
        # the chain's links: none to or between unseen points (None: every one)
        self._linked = None if self.seen.all() else self.seen[:-1] & self.seen[1:]
        self.unseen = self._stretches(~self.seen)

    def _stretches(self, mask: np.ndarray) -> list[tuple[float, float]]:
        """The runs of ``mask`` (K,) as stretches [s1, s2] of the rod (m), each point
        standing for half a spacing either side, within the rod's ends."""
        half = 0.5 * (self.s[1] - self.s[0]) if len(self.s) > 1 else 0.0
        end = self.foam.length_m / 2
        return [(float(max(self.s[a] - half, -end)), float(min(self.s[b] + half, end)))
                for a, b in true_runs(mask)]

    def _ref_len(self) -> int:
        """Samples just outside the inner edge where the foam's colour is read."""
        return max(3, int(round(self.p.foam_ref_px / self.p.step_px)))

    def _colour_distance(self, col: np.ndarray, bright: np.ndarray, first: int
                         ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Each sample's chromaticity distance (K, J) from the foam's colour, read in this
        frame just outside the inner edge (from sample ``first``), where the foam always
        is (the median of neighbouring points' readings, :meth:`_along_rod`); the foam's
        own scatter there (K, 1) (texture, noise), which is not "unlike"; that colour
        (K, C); and the foam's brightness there (K, 1). ``col`` (C, K, J) and its
        brightness ``bright`` (K, J) are the lines' (:meth:`_profiles`). Chromaticity,
        because shading and lighting change brightness, not hue."""
        chroma = col * (255.0 / np.maximum(bright, 30.0))
        window = chroma[:, :, first:first + self._ref_len()]
        ref = window.mean(axis=2)
        # the variance from the mean square (np.var's overhead is most of its time on
        # windows this short)
        spread = np.sqrt(np.maximum((window * window).mean(axis=2) - ref * ref, 0.0)
                         .sum(axis=0))
        level = bright[:, first:first + self._ref_len()].mean(axis=1)
        # (one running median for all five readings)
        read = self._along_rod(np.vstack([ref, spread, level]))
        ref, spread, level = read[:-2], read[-2], read[-1]
        diff = chroma - ref[:, :, None]
        np.square(diff, out=diff)
        return (np.sqrt(diff.sum(axis=0)), np.maximum(2.0 * spread, 2.0)[:, None], ref.T,
                level[:, None])

    def _along_rod(self, x: np.ndarray) -> np.ndarray:
        """A reading of the foam past the inner edge, per point (..., K), as the running
        median of ``REF_POINTS`` neighbours' along the rod (over the points in view): a
        highlight or a pore right at the inner edge spoils a few points' reading, while
        the light and the shadows across the rod change over more."""
        if self.seen.all():
            return _median_smooth(x, REF_POINTS).astype(x.dtype, copy=False)
        x = np.array(x)
        if self.seen.sum() >= REF_POINTS:
            x[..., self.seen] = _median_smooth(x[..., self.seen], REF_POINTS)
        return x

    def _islands(self, bright: np.ndarray, dist: np.ndarray, floor: np.ndarray,
                 ref_b: np.ndarray, first: int, tt: np.ndarray) -> np.ndarray | None:
        """Samples (K, J) of highlights and pores on the foam: much brighter or darker
        than the foam's colour read past the inner edge, with samples of the foam's
        colour and brightness again beyond them on the line, short of the idle outer
        edge (an object, however bright, has no foam beyond it; nor has the floor past
        the idle rod). None if there are none. ``bright`` is the lines' brightness (K,
        J); ``dist``, ``floor`` and the foam's brightness ``ref_b`` (K, 1) are
        :meth:`_colour_distance`'s."""
        hot = (bright > HIGHLIGHT_GAIN * ref_b) | (bright * HIGHLIGHT_GAIN < ref_b)
        hot[:, :first] = False
        # beyond the idle outer edge nothing is foam again: no island starts there
        short = tt[None, :] < self.t_idle[:, None] - 2.0 * self.p.step_px
        hot &= short
        if not hot.any():
            return None
        level = bright / np.maximum(ref_b, 1e-6)
        # foam-coloured as E_f counts it: less than one unit of "unlike"
        like = (dist <= floor + self.p.foam_colour_scale) \
            & (np.abs(level - 1.0) <= FOAM_LEVEL_TOL) & short
        run = like[:, :-2] & like[:, 1:-1] & like[:, 2:]        # three foam samples in a row
        # is there such a run anywhere beyond each sample? (before the last one's start)
        last = _last_true(run)
        island = hot & (np.arange(like.shape[1])[None, :] < last[:, None])
        return island if island.any() else None

    def _shading(self, dist: np.ndarray, floor: np.ndarray, ref: np.ndarray, first: int,
                 tt: np.ndarray) -> np.ndarray:
        """Samples (K, J) whose edges are shading on the foam (a shadow's border, where
        its top rounds off into its face): of the foam's hue, beyond doubt, on both
        sides, a sample apart, and with the foam's colour going on from there to where
        it ends, no farther out than the idle outer edge (the foam only ever gives way).
        An object of the foam's hue pressing in has that hue on past the idle edge: its
        edge is kept. Only a foam with a colour of its own (``ref``, the chromaticity
        :meth:`_colour_distance` read) tells shading from an edge this way (its hue does
        not change in a shadow); for a gray one, none."""
        out = np.zeros(dist.shape, bool)
        grey = ref - 85.0
        saturated = np.einsum("kc,kc->k", grey, grey) > SHADING_MIN_CHROMA ** 2
        if not saturated.any():
            return out
        # the foam's hue beyond doubt: half of E_f's unit of "unlike" (an object of a
        # nearly equal hue, a brown one on an orange foam, is not the foam's)
        like = dist <= floor + SHADING_HUE_SHARE * self.p.foam_colour_scale
        like[:, :first] = True
        reach = max(1, int(round(SHADING_REACH_PX / self.p.step_px)))
        inside = _all_within(like, reach)
        # the foam's colour must end (a sample not of it) no farther out than the limit:
        # a sample is shading only up to the last such end within the limit
        n = like.shape[1]
        idx = np.arange(n)[None, :]
        limit = (self.t_idle - tt[0]) / self.p.step_px + 2 * reach
        end = _last_true(~like & (idx <= limit[:, None]))
        inside &= idx <= end[:, None]
        out[saturated] = inside[saturated]
        return out

    def _foam_term(self, dist: np.ndarray, floor: np.ndarray, first: int,
                   island: np.ndarray | None = None) -> np.ndarray:
        """E_f (K, J) in [0, 1]: how unlike foam the samples between the inner edge and
        each candidate are, from :meth:`_colour_distance`'s ``dist`` and ``floor``; a
        highlight on the foam (``island``) counts as foam."""
        unlike = (dist[:, first:] - floor) * np.float32(1.0 / self.p.foam_colour_scale)
        np.maximum(unlike, 0.0, out=unlike)
        np.minimum(unlike, 2.0, out=unlike)
        if island is not None:
            unlike[island[:, first:]] = 0.0
        out = np.zeros(dist.shape, np.float32)
        # the running mean along each line (the reciprocal counts made once per length)
        n = unlike.shape[1]
        rec = self._mean_weights.get(n)
        if rec is None:
            rec = self._mean_weights[n] = 1.0 / np.arange(1, n + 1, dtype=np.float32)
        _row_cumsum(unlike, out=out[:, first:])
        out[:, first:] *= rec
        return np.minimum(out, 1.0, out=out)

    @property
    def outer_idle_px(self) -> np.ndarray:
        """The idle outer snake (K, 2) px: the zero of delta."""
        return self.inner_idle + self.t_idle[:, None] * self.out_dir

    def _along(self, a: np.ndarray) -> np.ndarray:
        """Foam-plane position (m) along each line's normal at offsets ``a`` (K,) or
        (N, K) px from the idle inner point, by linear interpolation in the line's
        table."""
        step = self._line_a[1] - self._line_a[0]
        x = np.clip((a - self._line_a[0]) / step, 0, len(self._line_a) - 1.001)
        i = x.astype(int)
        f = x - i
        rows = np.arange(a.shape[-1])
        return self._line_m[rows, i] * (1 - f) + self._line_m[rows, i + 1] * f

    def _snap_inner(self, idle: np.ndarray) -> np.ndarray:
        """Inner snake on the idle frame, point by point (SPEC section 3): the middle
        point searches widely around the rough rod position, each next point near where
        its neighbour snapped; returns offsets (px) along the lines from the model.

        Every line's edge profile is sampled once, over a band that holds the middle
        point's search and a neighbour's step beyond it; the walk from point to point
        then only reads those profiles (one image lookup instead of one per point). A
        walk that leaves the band goes on with a search of its own."""
        k = len(self.s)
        mid = k // 2
        p = self.p
        r, near = p.inner_search_px, p.inner_track_px
        band = np.arange(-(r + 2 * near), r + 2 * near + 1e-9, p.step_px)
        g = self._profiles(idle, self.inner_model_px, band)
        inner = (np.abs(band) <= r + 1e-9)
        inner[[0, -1]] = False
        j = int(np.flatnonzero(inner)[np.argmax(g[mid][inner])])
        off = np.zeros(k)
        off[mid] = _refine(band, g[mid:mid + 1], np.array([j]))[0]
        # a neighbour's step: the samples within ``near`` of where it snapped, less the
        # window's two ends (the sub-pixel step needs a sample either side)
        half = int(round(near / p.step_px)) - 1
        rows = g.tolist()           # the walk reads single samples: plain floats are faster
        t0, n = float(band[0]), len(band)
        for order in (range(mid + 1, k), range(mid - 1, -1, -1)):
            prev = mid
            for i in order:
                c = int(round((off[prev] - t0) / p.step_px))
                if c - half < 1 or c + half > n - 2:
                    o = self.inner_model_px[i:i + 1] + off[prev] * self.out_dir[i:i + 1]
                    off[i] = off[prev] + self._edge_search(idle, o, -near, near)[0][0]
                else:
                    row = rows[i]
                    jj = max(range(c - half, c + half + 1), key=row.__getitem__)
                    off[i] = t0 + p.step_px * (jj + _parabola(row[jj - 1], row[jj],
                                                              row[jj + 1]))
                prev = i
        return _median_smooth(off, 5)

    def _width_m(self, inner_off: np.ndarray, t: np.ndarray) -> np.ndarray:
        """Foam width (m) between the inner point (offset ``inner_off`` px from idle along
        the line) and the outer point ``t`` px beyond it."""
        out, inn = self._along(np.stack([inner_off + t, inner_off]))
        return out - inn

    def _outer(self, frame: np.ndarray, inner: np.ndarray
               ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray,
                          np.ndarray]:
        """The outer snake: per point a 1-D search along d(s) from its inner reference
        point ``inner`` (K, 2) px, the whole snake chosen at once. Returns the offsets t
        (K,) px from the inner points, the edge strengths G (K, J), the chosen samples
        (K,), every sample's own score (K, J), the samples' offsets (J,) px and the
        lines' brightness (K, J)."""
        p = self.p
        t_min = p.min_width_frac * float(self.width_model_px.min())
        t_max = float(self.t_idle.max()) + p.outer_margin_m / self.foam.width_m \
            * float(self.width_model_px.max())
        tt = np.arange(t_min, t_max + 1e-9, p.step_px)
        g, col = self._profiles(frame, inner, tt, colours=True)
        e_bar = max(self.e_bar, 1e-6)
        # E_j: edge strength accumulated from just past the inner edge to just before xi
        start = int(np.ceil(3 * p.blur_px / p.step_px))
        guard = int(np.ceil(2.5 * p.blur_px / p.step_px))
        # no edges inside the foam: a highlight on its top (a lamp's reflection, brighter
        # than the foam and with foam again beyond it) has edges that are not the rod's
        bright = col.sum(axis=0)
        dist, dist_floor, ref, ref_b = self._colour_distance(col, bright, start + guard)
        island = self._islands(bright, dist, dist_floor, ref_b, start + guard, tt)
        reach = int(np.ceil((3.0 * p.blur_px + 2.0 * p.step_px) / p.step_px))
        near = self._shading(dist, dist_floor, ref, start + guard, tt)
        if island is not None:
            near |= ~_all_within(~island, reach)
        if near.any():
            np.minimum(g, _row_median(g)[:, None], out=g, where=near)
        # only edges count as jumped, not the noise floor every line has (a line holds
        # one or two edges among some 200 samples, so its mean is about its floor)
        floor = g.mean(axis=1, keepdims=True)
        csum = _row_cumsum(np.maximum(g - 2.0 * floor, 0.0)) * p.step_px
        base = csum[:, start:start + 1]
        jumped = np.zeros_like(g)
        jumped[:, start + guard:] = csum[:, start:-guard] - base
        # ... and never a candidate's own edge: a blurred edge (a compressed stream, a
        # fine sensor) is wider than the guard, so at each local maximum (the chain's
        # states) the sum stops at the valley before it too (csum never falls)
        # (a ripple below the floor adds nothing to csum along its own flank: only the
        # edges' maxima need it)
        ripple = g < 2.0 * floor
        peak, valley = _extrema(g)
        pk = np.flatnonzero(peak & ~ripple)
        vl = np.flatnonzero(valley)
        n = g.shape[1]
        before = np.searchsorted(vl, pk) - 1
        own = np.where(before >= 0, vl[np.maximum(before, 0)], 0)
        own = np.maximum(own, pk - pk % n)          # a valley on the same line, or its start
        deep = pk % n >= start + guard
        pk, own = pk[deep], own[deep]
        flat, cflat = jumped.ravel(), csum.ravel()
        b = base.ravel()[pk // n]
        flat[pk] = np.maximum(np.minimum(cflat[pk - guard], cflat[own]), b) - b
        width_scale = 3.0 * p.blur_px            # one edge's integral ~ e_bar * this
        e_jump = np.minimum(jumped / (e_bar * width_scale), 1.0)
        e_foam = self._foam_term(dist, dist_floor, start + guard, island)
        fixed = -np.minimum(g, e_bar) / e_bar + p.w_jump * e_jump + p.w_foam * e_foam
        # consecutive frames: contact grows and shrinks, it does not flicker
        moved = np.abs(tt.astype(np.float32)[None, :] - self.t.astype(np.float32)[:, None])
        moved *= self._time_gain
        np.minimum(moved, 1.0, out=moved)
        moved *= np.float32(p.w_time)
        fixed += moved
        # what the camera does not see has no say: no cost of its own, and no step to or
        # from it (it neither pulls nor holds a seen neighbour at the image's border)
        fixed[~self.seen] = 0.0
        # the foam's face is continuous along the rod: the whole snake at once, each step
        # between neighbours costing in proportion to its length up to a cap
        j = _chain_min(fixed, g, tt, self.m_per_px, p.w_step, p.step_cap,
                       linked=self._linked,
                       ripple=ripple, peak=peak)
        rows = np.arange(len(j))
        j = _local_peak(g, j, 2)
        t = _refine(tt, g, j)              # the same sub-pixel estimator as at start-up
        if not self.seen.all() and self.seen.any():
            # an unseen point stands where its nearest seen one does (for the weak
            # edges' neighbours below, the last frame's prior and the overlay)
            k = np.arange(len(t))
            t[~self.seen] = np.interp(k[~self.seen], k[self.seen], t[self.seen])
        # weak edges are dragged by their neighbours: a point on a weak edge far off the
        # line through its neighbours goes to the edge near that line, if there is one
        # at least half as strong
        left = np.concatenate((t[1:2], t[:-1]))
        right = np.concatenate((t[1:], t[-2:-1]))
        pred = 0.5 * (left + right)
        cand = (g[rows, j] < p.weak_edge * e_bar) & (np.abs(t - pred) > p.drag_px)
        if cand.any():
            idx = np.flatnonzero(cand)
            jp = np.clip(np.round((pred[idx] - tt[0]) / p.step_px).astype(int), 1,
                         len(tt) - 2)
            jd = _local_peak(g[idx], jp, int(round(2.0 / p.step_px)))
            ok = g[idx, jd] >= 0.5 * g[idx, j[idx]]
            idx, jd = idx[ok], jd[ok]
            j[idx] = jd
            t[idx] = _refine(tt, g[idx], jd)
        if self.rim_gap_px is not None:
            self._rim_centre(t, j, g, peak, bright, tt)
        return t, g, j, fixed, tt, bright

    def _dense(self, frame: np.ndarray, inner: np.ndarray, t: np.ndarray, c: Contact,
               delta: np.ndarray, contour: np.ndarray, hidden: np.ndarray | None = None
               ) -> Detail:
        """A contact's outline ``DENSE_STEPS`` times as fine as the snake: between each
        two of its points, lines interpolated from theirs, each searched for the edge
        near the neighbours' (a circle's radius from a light touch's few points is
        mostly their noise; three times the points, a third of its variance). Lines
        next to a ``hidden`` point (K,) are left out: what they find is a wall."""
        i = np.arange(c.i0, c.i1 + 1)
        if len(i) < 2:                  # one point: nothing between, its own outline
            return Detail(self.s[i], delta[i], contour[i], self.normals[i])
        frac = np.arange(DENSE_STEPS) / DENSE_STEPS
        a = np.r_[(i[:-1, None] + frac[None, :]).ravel(), float(i[-1])]
        lo = np.minimum(np.floor(a).astype(int), len(self.s) - 2)
        w = (a - lo)[:, None]

        def lerp(x: np.ndarray) -> np.ndarray:
            x2 = x if x.ndim == 2 else x[:, None]
            out = x2[lo] * (1 - w) + x2[lo + 1] * w
            return out if x.ndim == 2 else out[:, 0]
        dirs = lerp(self.out_dir)
        dirs /= np.linalg.norm(dirs, axis=1, keepdims=True)
        org = lerp(inner)
        t0 = lerp(t)
        r = 3.0
        tt = np.arange(-r - 3, r + 3 + 1e-9, self.p.step_px)
        g = self._profiles(frame, org + t0[:, None] * dirs, tt, dirs=dirs)
        inside = np.abs(tt) <= r + 1e-9
        jj = np.flatnonzero(inside)[np.argmax(g[:, inside], axis=1)]
        td = t0 + _refine(tt, g, np.clip(jj, 1, len(tt) - 2))
        normals = lerp(self.normals)
        normals /= np.linalg.norm(normals, axis=1, keepdims=True)
        ends = self.cam.pixel_to_plane(np.vstack([org, org + td[:, None] * dirs]))
        width = np.einsum("kc,kc->k", ends[len(a):] - ends[:len(a)], normals)
        delta = lerp(self.width_idle_m) - width
        contour = lerp(self._inner_model) + (self.foam.width_m - delta)[:, None] * normals
        keep = slice(None) if hidden is None else ~(hidden[lo] | hidden[lo + 1])
        return Detail(lerp(self.s)[keep], delta[keep], contour[keep], normals[keep])

    def track(self, frame: np.ndarray, detail: bool = False) -> Measurement:
        """Measure one frame (the same size as the idle frame); with ``detail``, each
        contact's finer outline too (``Measurement.detail``, for its primitive's radius)."""
        if self.t_idle is None:
            raise RuntimeError("FoamTracker.track before initialise")
        p = self.p
        # inner snake: re-found near its idle place (absorbs camera and plate motion)
        r = p.inner_track_px
        off, _ = self._edge_search(frame, self.inner_idle, -r, r)
        off = _median_smooth(off, 7)
        inner = self.inner_idle + off[:, None] * self.out_dir
        t, g, j, _, _, _ = self._outer(frame, inner)
        rows = np.arange(len(j))
        e_bar = min(max(float(g[rows, j].mean()), 0.2 * self.e_bar), 5 * self.e_bar)
        self.t = t
        self.e_bar = 0.8 * self.e_bar + 0.2 * e_bar
        width = self._width_m(off, t)
        delta = self.width_idle_m - width
        delta[~self.seen] = 0.0             # what the camera does not see is no contact
        outer = inner + t[:, None] * self.out_dir
        # the contacts' noise floor: the calibrated one, or what this camera shows now (a
        # compressed stream's blocks, a coarse sensor), judged from the snake's roughness
        seen = delta[self.seen]
        now = _roughness(seen)
        self.roughness_m = 0.8 * self.roughness_m + 0.2 * now
        noise = max(p.noise_m, ROUGHNESS_TO_NOISE * max(now, self.roughness_m))
        rim = self._on_other_border(t, delta, noise) & self.seen
        if rim.any():
            delta[rim] = 0.0
            width[rim] = self.width_idle_m[rim]
        cts = contacts(self.foam, self.s, delta, noise)
        hidden = None
        if cts:
            hidden, est = self._hidden_flanks(delta, cts, self.outline_noise_m)
            if hidden.any():
                # the same contacts, their hidden flanks at what the camera allows
                before = delta.copy()
                delta[hidden] = est[hidden]
                cts = [changed_contact(self.foam, self.s, c, before, delta) for c in cts]
        # an idle frame, and not a shallow push all along the rod that no region shows
        # (a mean shift far above what noise gives): its width refines the zero
        seen = delta[self.seen]             # the rim's other border read idle
        idle = not cts and (len(seen) == 0 or abs(float(seen.mean()))
                            < 3.0 * noise / np.sqrt(len(seen)))
        if idle and self.zero_count < p.zero_frames:
            # the rod is idle: refine the zero of delta with this frame (running mean of
            # the first frames), which averages the single idle frame's noise away
            self.zero_count += 1
            self.width_idle_m += (width - self.width_idle_m) / self.zero_count
        contour = self._inner_model + (self.foam.width_m - delta)[:, None] * self.normals
        shift = float(off[self.seen].mean()) if self.seen.any() else 0.0
        fine = [self._dense(frame, inner, t, c, delta, contour, hidden)
                for c in cts] if detail else []
        return Measurement(s_m=self.s, delta_m=delta, outer_px=outer, inner_px=inner,
                           contacts=cts, inner_shift_px=shift, edge_strength=e_bar,
                           contour_m=contour, unseen=list(self.unseen), detail=fine,
                           hidden=self._stretches(hidden) if hidden is not None else [])


def _roughness(x: np.ndarray) -> float:
    """The scatter of a profile along the rod about its median (its units, robust: a
    contact over less than half the rod hardly moves it; a shallow push along all of
    it moves the median, not the scatter)."""
    if len(x) < 5:
        return 0.0
    return float(1.4826 * _row_median(np.abs(x - _row_median(x))))


def _chain_min(cost: np.ndarray, g: np.ndarray, t_px: np.ndarray, m_per_px: np.ndarray,
               slope: float, cap: float, keep: int = CHAIN_CANDIDATES,
               linked: np.ndarray | None = None, ripple: np.ndarray | None = None,
               peak: np.ndarray | None = None) -> np.ndarray:
    """The sample j_i per point (K,) minimising ``sum_i cost[i, j_i]`` plus, between
    neighbours, ``min(slope * |x_i - x_{i-1}|, cap)`` where x = ``t_px[j] * m_per_px``
    (m; ``slope`` per m), by dynamic programming along the chain. A point sits on an
    edge, so its states are the ``keep`` local maxima of its edge strength ``g`` (K, J)
    of least cost (a line with fewer pads with costly ones): a state dearer than its
    line's best by more than twice the cap is never chosen. Where ``ripple`` (K, J)
    says which samples are no edges at all (the noise floor's, many on a long line),
    those maxima only fill the states the edges leave: a dear edge beside a contact is
    still a state. Neighbours i, i+1 where ``linked[i]`` (K-1,) is False
    step for free. ``peak`` is :func:`_peaks` of ``g``, when known."""
    k, n = cost.shape
    m = min(keep, n - 2)
    if peak is None:
        peak = _peaks(g)
    # pads: dear (among themselves the first samples first, as every tie)
    key = np.where(peak, cost, PAD_COST)
    if ripple is not None:
        # (a state's cost is far below NOISE_RANK: the key tells a ripple, and its cost;
        # a pad stays a pad)
        np.add(key, NOISE_RANK, out=key, where=ripple)
    cand, kval = _least_per_row(key, m)
    cval = np.where(kval >= PAD_COST, PAD_COST,
                    np.where(kval >= 0.5 * NOISE_RANK, kval - NOISE_RANK, kval))
    x = t_px[cand] * m_per_px[:, None]
    # a step's cost with the next point's own cost folded in: (K-1, from, to)
    step = np.minimum(slope * np.abs(x[:-1, :, None] - x[1:, None, :]), cap)
    if linked is not None:
        step *= linked[:, None, None]
    step += cval[1:, None, :]
    pick = _chain_walk(cval[0], step)
    return cand[np.arange(k), pick]


def _least_per_row(key: np.ndarray, m: int) -> tuple[np.ndarray, np.ndarray]:
    """The indices (K, m) of the ``m`` least values of each row of ``key`` (K, J), in
    the row's order, and those values. A partition finds each row's m-th least value
    (numpy's argpartition costs three times as much) and a comparison the rest; equal
    values are told apart by their index, far below any cost's resolution."""
    k, n = key.shape
    sel = key + TIE_STEP * np.arange(n)
    mask = sel <= np.partition(sel, m - 1, axis=1)[:, m - 1:m]
    rows, cols = np.nonzero(mask)
    if len(cols) != k * m:          # a NaN: never found by the comparison
        cand = np.argpartition(sel, m - 1, axis=1)[:, :m]
        return cand, np.take_along_axis(key, cand, axis=1)
    return cols.reshape(k, m), key[rows, cols].reshape(k, m)


def _chain_walk(first: np.ndarray, step: np.ndarray) -> list[int]:
    """The states (K,) of least total cost along a chain: ``first`` (M,) the first
    point's costs, ``step`` (K-1, M, M) from each state of point i to each of point
    i+1, the latter's own cost included. The chain is solved from both ends at once,
    one batched step per two points (the loop's cost is numpy's per call, not the
    arithmetic), and the halves are joined where they meet."""
    k, m = len(step) + 1, len(first)
    nb = (k - 1) // 2                   # steps from the end; from the start, the rest
    nf = k - 1 - nb
    # forward: fwd[i] is the least cost of reaching each state of point i (its own
    # cost included); backward: bwd[i] of going on from it to the end (its own not)
    pair = np.empty((nb, 2, m, m))
    pair[:, 0] = step[:nb]
    pair[:, 1] = step[::-1][:nb].transpose(0, 2, 1)   # from point i+1 back to i
    hist = np.empty((nb + 1, 2, m, 1))   # a column per state: added across the rows
    hist[0, 0, :, 0] = first
    hist[0, 1] = 0.0
    buf = np.empty((2, m, m))
    add, least = np.add, np.minimum.reduce
    pairs, cols, rows = list(pair), list(hist), list(hist[:, :, :, 0])
    for i in range(nb):
        add(pairs[i], cols[i], out=buf)
        least(buf, 1, out=rows[i + 1])
    fwd = np.empty((nf + 1, m))
    fwd[:nb + 1] = hist[:, 0, :, 0]
    if nf > nb:                         # an odd number of steps: one more forward
        fwd[nf] = (step[nb] + fwd[nb][:, None]).min(axis=0)
    bwd = hist[::-1, 1, :, 0]           # points nf .. k-1
    # where the halves meet (point nf), the best state; then each half's best moves
    # from it, all points at once, and the walks out to both ends
    state = int((fwd[nf] + bwd[0]).argmin())
    back = (step[:nf] + fwd[:nf, :, None]).argmin(axis=1).tolist()
    ahead = (step[nf:] + bwd[1:, None, :]).argmin(axis=2).tolist()
    pick = [state] * k
    s = state
    for i in range(nf - 1, -1, -1):
        s = back[i][s]
        pick[i] = s
    s = state
    for i in range(nf, k - 1):
        s = ahead[i - nf][s]
        pick[i + 1] = s
    return pick


#: the derivative of the binomial smoothing [1 4 6 4 1] by a central difference, as
#: :meth:`FoamTracker._profiles` takes it, over offsets -3..3
_SMOOTH_DIFF = np.array([-1.0, -4.0, -5.0, 0.0, 5.0, 4.0, 1.0])
_SMOOTH_DIFF_ROW = _SMOOTH_DIFF.astype(np.float32)[None, :]


def _polarity(bright: np.ndarray, j: np.ndarray) -> np.ndarray:
    """Per row of ``bright`` (K, J), the sign (-1, 0, 1) of its derivative at samples
    ``j`` (K,) or (K, M), smoothed as the edge strength G is: which way an edge steps."""
    n = bright.shape[1]
    cols = np.clip(j[..., None] + np.arange(-3, 4), 0, n - 1)
    rows = np.arange(len(j)).reshape((-1,) + (1,) * (cols.ndim - 1))
    return np.sign(bright[rows, cols] @ _SMOOTH_DIFF)


def _extrema(g: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Where each row of ``g`` (K, J) has a local maximum, and a local minimum (bool,
    K, J; a plateau counts at its last sample, the rows' ends never), both from one
    difference along the rows."""
    d = g[:, 1:] - g[:, :-1]
    peak = np.zeros(g.shape, bool)
    valley = np.zeros(g.shape, bool)
    peak[:, 1:-1] = (d[:, :-1] >= 0) & (d[:, 1:] < 0)
    valley[:, 1:-1] = (d[:, :-1] <= 0) & (d[:, 1:] > 0)
    return peak, valley


def _peaks(g: np.ndarray) -> np.ndarray:
    """The local maxima of :func:`_extrema`."""
    return _extrema(g)[0]


def _last_true(mask: np.ndarray) -> np.ndarray:
    """Per row of ``mask`` (K, J) the index of its last True, -1 where none."""
    n = mask.shape[1]
    last = n - 1 - np.argmax(mask[:, ::-1], axis=1)
    return np.where(mask.any(axis=1), last, -1)


def _all_within(mask: np.ndarray, r: int) -> np.ndarray:
    """True where every sample of ``mask`` (K, J) within ``r`` along the row is (the
    rows' ends: what is there)."""
    out = mask.copy()
    for o in range(1, r + 1):
        out[:, o:] &= mask[:, :-o]
        out[:, :-o] &= mask[:, o:]
    return out


def _local_peak(g: np.ndarray, j: np.ndarray, r: int) -> np.ndarray:
    """The index of the largest ``g`` within ``r`` samples of ``j``, kept off the ends."""
    n = g.shape[1]
    cand = np.clip(j[:, None] + np.arange(-r, r + 1), 1, n - 2)
    # flat indices: one gather instead of take_along_axis's
    row = np.arange(len(j)) * n
    cand += row[:, None]
    best = np.argmax(g.ravel()[cand], axis=1)
    return cand[np.arange(len(j)), best] - row


def _refine(t: np.ndarray, score: np.ndarray, j: np.ndarray) -> np.ndarray:
    """Sub-sample peak position of ``score`` around index ``j`` (parabola)."""
    flat = score.ravel()
    at = np.arange(len(j)) * score.shape[1] + j
    a, b, c = flat[at - 1], flat[at], flat[at + 1]
    den = a - 2 * b + c
    ok = np.abs(den) > 1e-12
    frac = 0.5 * (a - c) / np.where(ok, den, 1.0)
    frac[~ok] = 0.0
    np.clip(frac, -0.5, 0.5, out=frac)
    return t[j] + frac * (t[1] - t[0])


def _parabola(a: float, b: float, c: float) -> float:
    """:func:`_refine`'s sub-sample step (in samples) for one peak b between a and c."""
    den = a - 2.0 * b + c
    return min(max(0.5 * (a - c) / den, -0.5), 0.5) if abs(den) > 1e-12 else 0.0


def _median_smooth(x: np.ndarray, k: int) -> np.ndarray:
    """Running median of odd width k along the last axis of ``x`` (K,) or (N, K) (the
    ends repeat the end values, as ``scipy.ndimage.median_filter``'s "nearest"; a
    partition of the windows, gathered by index, is faster on rows this short)."""
    n, h = x.shape[-1], k // 2
    win = _WINDOWS.get((n, k))
    if win is None:
        win = _WINDOWS[(n, k)] = np.clip(np.arange(n)[:, None] + np.arange(-h, h + 1),
                                         0, n - 1)
    return np.partition(x[..., win], h, axis=-1)[..., h]


#: the running median's windows, per row length and width: indices (K, k)
_WINDOWS: dict[tuple[int, int], np.ndarray] = {}


def _row_median(x: np.ndarray) -> np.ndarray | float:
    """The median of a 1-D array, or of each row of a 2-D one (as ``np.median``, without
    its overhead: these are short rows, read every frame)."""
    n = x.shape[-1]
    h = n // 2
    srt = np.sort(x, axis=-1)       # on short rows faster than a partition
    return srt[..., h] if n % 2 else 0.5 * (srt[..., h - 1] + srt[..., h])


def _row_cumsum(x: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
    """The running sum along each row of ``x`` (K, J) float32, as float32 (into ``out``
    when given): the difference of consecutive rows of OpenCV's integral image, in
    double (numpy's cumsum along rows this short costs twice as much, and rounds more)."""
    whole = cv2.integral(x, sdepth=cv2.CV_64F)
    if out is None:
        out = np.empty(x.shape, np.float32)
    return np.subtract(whole[1:, 1:], whole[:-1, 1:], out=out, casting="same_kind")
