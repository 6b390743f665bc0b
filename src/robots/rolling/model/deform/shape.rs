//! A profile from its segment curvatures, and its edge–edge contacts: the penetration of every
//! sample into the other edges, found through culling boxes.

use super::{CHUNK, CHUNKS, FINE, K, SUB};
use crate::robots::rolling::model::bending::BendingLaw;
use crate::robots::rolling::model::{Point, Rolling};

/// Edge–edge contact of a shape: each sample's penetration depth (m), and for a sample in
/// contact the edge and segment it penetrates deepest.
pub(super) struct Contacts {
    pub(super) depth: [[f64; FINE]; 3],
    pub(super) with: [[Option<(usize, usize)>; FINE]; 3],
}

/// A closed shape: the samples of each edge in the construction frame.
pub(super) struct Geometry {
    pub(super) fine: [[Point; FINE]; 3],
}

impl Geometry {
    /// The `3·K` profile nodes (each edge's first corner and its K − 1 interior nodes).
    pub(super) fn nodes(&self) -> Vec<Point> {
        self.fine
            .iter()
            .flat_map(|e| e.iter().step_by(SUB).take(K).copied())
            .collect()
    }
}

/// An axis-aligned box around a run of segments.
#[derive(Clone, Copy)]
pub(super) struct Aabb {
    pub(super) lo: Point,
    pub(super) hi: Point,
}

impl Aabb {
    /// Squared distance from `p` to the box (0 inside).
    pub(super) fn distance2(&self, p: Point) -> f64 {
        let dx = (self.lo[0] - p[0]).max(p[0] - self.hi[0]).max(0.0);
        let dy = (self.lo[1] - p[1]).max(p[1] - self.hi[1]).max(0.0);
        dx * dx + dy * dy
    }

    /// Squared distance between two boxes (0 when they overlap).
    pub(super) fn gap2(&self, o: &Aabb) -> f64 {
        let dx = (o.lo[0] - self.hi[0]).max(self.lo[0] - o.hi[0]).max(0.0);
        let dy = (o.lo[1] - self.hi[1]).max(self.lo[1] - o.hi[1]).max(0.0);
        dx * dx + dy * dy
    }
}

/// The model's deformation equations.
pub(super) struct System {
    pub(super) length: f64,
    pub(super) f: BendingLaw,
    pub(super) k_out: f64,
    pub(super) ratio: f64,
    pub(super) pressures: [f64; 3],
}

impl System {
    pub(super) fn new(model: &Rolling) -> Self {
        System {
            length: model.edge_length,
            f: model.free_bending(),
            k_out: model.k_out,
            ratio: model.contact_ratio,
            pressures: [0.0; 3],
        }
    }

    /// Builds the closed shape for `kappa`; `None` when the chords cannot close.
    ///
    /// Each edge is integrated sub-sample by sub-sample: a sub-arc of curvature κ and length ℓ
    /// is the chord `ℓ·sinc(κℓ/2)` turned by κℓ/2 from the tangent, so one (cos, sin) pair of
    /// κℓ/2 per segment rotates the tangent through all its sub-samples (the same points as
    /// integrating each from the segment's start, to rounding, at one `sin_cos` per segment
    /// instead of three trigonometric calls per sample).
    pub(super) fn geometry(&self, kappa: &[f64]) -> Option<Geometry> {
        let sub = self.length / (K * SUB) as f64;
        let mut fine = [[[0.0; 2]; FINE]; 3];
        for (i, pts) in fine.iter_mut().enumerate() {
            // Tangent direction and position.
            let (mut tx, mut ty, mut x, mut y) = (1.0_f64, 0.0_f64, 0.0_f64, 0.0_f64);
            for (j, &k) in kappa.get(i * K..(i + 1) * K)?.iter().enumerate() {
                let half = 0.5 * k * sub;
                let (sn, cs) = half.sin_cos();
                let c = if half.abs() < 1e-4 {
                    sub * (1.0 - half * half / 6.0)
                } else {
                    sub * sn / half
                };
                for q in 1..=SUB {
                    // The chord's direction, then the tangent at the sub-sample's end.
                    let (cx, cy) = (tx * cs - ty * sn, tx * sn + ty * cs);
                    x += c * cx;
                    y += c * cy;
                    (tx, ty) = (cx * cs - cy * sn, cx * sn + cy * cs);
                    pts[j * SUB + q] = [x, y];
                }
            }
        }
        let chord = |i: usize| -> Point { fine[i][FINE - 1] };
        let d = [0, 1, 2].map(|i| (chord(i)[0] * chord(i)[0] + chord(i)[1] * chord(i)[1]).sqrt());
        let [d1, d2, d3] = d;
        let tiny = 1e-9 * self.length;
        if !(d1 > tiny && d2 > tiny && d3 > tiny) {
            return None;
        }
        let x3 = (d1 * d1 + d3 * d3 - d2 * d2) / (2.0 * d1);
        let y3sq = d3 * d3 - x3 * x3;
        if y3sq.is_nan() || y3sq <= tiny * tiny {
            return None;
        }
        let corners = [[0.0, 0.0], [d1, 0.0], [x3, -y3sq.sqrt()]];
        for (i, pts) in fine.iter_mut().enumerate() {
            let (a, b) = (corners[i], corners[(i + 1) % 3]);
            // The rotation taking the chord c onto the side b − a (both of length D_i):
            // cos = c·(b − a)/D², sin = c × (b − a)/D².
            let c = pts[FINE - 1];
            let (ux, uy) = (b[0] - a[0], b[1] - a[1]);
            let d2 = d[i] * d[i];
            let (co, sn) = ((c[0] * ux + c[1] * uy) / d2, (c[0] * uy - c[1] * ux) / d2);
            for p in pts.iter_mut() {
                *p = [a[0] + co * p[0] - sn * p[1], a[1] + sn * p[0] + co * p[1]];
            }
            // The rotation lands the end on the next corner up to rounding; make it exact so
            // adjacent edges share their corner.
            pts[FINE - 1] = b;
        }
        Some(Geometry { fine })
    }

    /// Penetration depths of every sample of every edge into the other two edges (m), and for
    /// each sample in contact the edge and segment of the deepest one.
    pub(super) fn penetrations(&self, geo: &Geometry) -> Contacts {
        let cutoff = 0.1 * self.length;
        let boxes: [[Aabb; CHUNKS]; 3] = [0, 1, 2].map(|i| {
            let e = &geo.fine[i];
            std::array::from_fn(|c| {
                let run = &e[c * CHUNK..=((c + 1) * CHUNK).min(FINE - 1)];
                let (mut lo, mut hi) = (run[0], run[0]);
                for p in run {
                    lo = [lo[0].min(p[0]), lo[1].min(p[1])];
                    hi = [hi[0].max(p[0]), hi[1].max(p[1])];
                }
                Aabb { lo, hi }
            })
        });
        let cut2 = cutoff * cutoff;
        let mut out = Contacts {
            depth: [[0.0; FINE]; 3],
            with: [[None; FINE]; 3],
        };
        let mut near = [0usize; CHUNKS];
        for i in 0..3 {
            for (ci, bi) in boxes[i].iter().enumerate() {
                let first = ci * CHUNK;
                let last = (first + CHUNK).min(FINE - 1);
                for j in (0..3).filter(|&j| j != i) {
                    // Only chunks of edge j within the cutoff of this chunk can be in contact.
                    let mut n = 0;
                    for (cj, bj) in boxes[j].iter().enumerate() {
                        if bi.gap2(bj) < cut2 {
                            near[n] = cj;
                            n += 1;
                        }
                    }
                    if n == 0 {
                        continue;
                    }
                    for m in first..=last {
                        let p = geo.fine[i][m];
                        let (d, s) = penetration(p, &geo.fine[j], &boxes[j], &near[..n], cut2);
                        if d > out.depth[i][m] {
                            out.depth[i][m] = d;
                            out.with[i][m] = Some((j, s));
                        }
                    }
                }
            }
        }
        out
    }

    /// The depths of the contacts `held` (each to the feature it had) in the shape `geo`.
    pub(super) fn held_depths(&self, geo: &Geometry, held: &Contacts) -> [[f64; FINE]; 3] {
        std::array::from_fn(|i| {
            std::array::from_fn(|m| match held.with[i][m] {
                Some((j, s)) => held_penetration(geo.fine[i][m], &geo.fine[j], s),
                None => 0.0,
            })
        })
    }
}

/// Updates `best` (a squared distance) and `hit` (segment, clamped parameter) with the closest
/// point to `p` on segments `segs` of `edge` that is nearer than √`best`.
pub(super) fn closest(
    p: Point,
    edge: &[Point],
    segs: std::ops::Range<usize>,
    best: &mut f64,
    hit: &mut Option<(usize, f64)>,
) {
    for s in segs {
        let (a, e) = (edge[s], edge[s + 1]);
        let (tx, ty) = (e[0] - a[0], e[1] - a[1]);
        let len2 = tx * tx + ty * ty;
        if len2 <= 0.0 {
            continue;
        }
        let u = (((p[0] - a[0]) * tx + (p[1] - a[1]) * ty) / len2).clamp(0.0, 1.0);
        let (dx, dy) = (p[0] - a[0] - u * tx, p[1] - a[1] - u * ty);
        let dist2 = dx * dx + dy * dy;
        if dist2 < *best {
            *best = dist2;
            *hit = Some((s, u));
        }
    }
}

/// Penetration of `p` past the sampled edge `edge` towards its exterior (m) and the segment of
/// its closest point; 0 when `p` is on the interior side, beyond the edge's ends, or farther
/// than √`cut2`. Only the chunks `near` of `edge` (boxes `boxes`) are searched, the nearest box
/// first: the closest segment found in it usually bounds the search so that the other boxes
/// are skipped on their box distance alone (near a shared corner every chunk of the other edge
/// within the cutoff is "near").
pub(super) fn penetration(
    p: Point,
    edge: &[Point],
    boxes: &[Aabb],
    near: &[usize],
    cut2: f64,
) -> (f64, usize) {
    let mut best = cut2;
    let mut hit: Option<(usize, f64)> = None;
    let chunk = |b: usize| b * CHUNK..((b + 1) * CHUNK).min(edge.len() - 1);
    let mut gaps = [0.0; CHUNKS];
    let mut nearest = None;
    for (g, &b) in gaps.iter_mut().zip(near) {
        *g = boxes[b].distance2(p);
        if *g < best && nearest.is_none_or(|(_, d)| *g < d) {
            nearest = Some((b, *g));
        }
    }
    let Some((first, _)) = nearest else {
        return (0.0, 0);
    };
    closest(p, edge, chunk(first), &mut best, &mut hit);
    for (&g, &b) in gaps.iter().zip(near) {
        if b != first && g < best {
            closest(p, edge, chunk(b), &mut best, &mut hit);
        }
    }
    match hit {
        Some((s, u)) => (depth(p, edge, s, u, best), s),
        None => (0.0, 0),
    }
}

/// Penetration (m) of `p` into `edge` restricted to segment `s` and its two neighbours: the
/// contact of a sample held to the closest feature it had, for the Jacobian (a perturbation
/// moves the closest point by far less than a segment).
pub(super) fn held_penetration(p: Point, edge: &[Point], s: usize) -> f64 {
    let (mut best, mut hit) = (f64::INFINITY, None);
    closest(
        p,
        edge,
        s.saturating_sub(1)..(s + 2).min(edge.len() - 1),
        &mut best,
        &mut hit,
    );
    match hit {
        Some((s, u)) => depth(p, edge, s, u, best),
        None => 0.0,
    }
}

/// The signed part of [`penetration`]: `p` at squared distance `dist2` from its closest point
/// (segment `s`, parameter `u`) of `edge`; 0 at an end of the edge or on its interior side.
pub(super) fn depth(p: Point, edge: &[Point], s: usize, u: f64, dist2: f64) -> f64 {
    let segs = edge.len() - 1;
    // Left of the clockwise traversal: the exterior. Unit length only where two are summed
    // (a vertex's pseudo-normal); on a segment only the side matters.
    let outward = |k: usize| -> Point {
        let (a, e) = (edge[k], edge[k + 1]);
        [-(e[1] - a[1]), e[0] - a[0]]
    };
    let normal = |k: usize| -> Point {
        let n = outward(k);
        let len = (n[0] * n[0] + n[1] * n[1]).sqrt().max(f64::MIN_POSITIVE);
        [n[0] / len, n[1] / len]
    };
    let (c, n) = if u <= 0.0 {
        if s == 0 {
            return 0.0;
        }
        let (n0, n1) = (normal(s - 1), normal(s));
        (edge[s], [n0[0] + n1[0], n0[1] + n1[1]])
    } else if u >= 1.0 {
        if s + 1 == segs {
            return 0.0;
        }
        let (n0, n1) = (normal(s), normal(s + 1));
        (edge[s + 1], [n0[0] + n1[0], n0[1] + n1[1]])
    } else {
        let a = edge[s];
        let e = edge[s + 1];
        (
            [a[0] + u * (e[0] - a[0]), a[1] + u * (e[1] - a[1])],
            outward(s),
        )
    };
    let side = (p[0] - c[0]) * n[0] + (p[1] - c[1]) * n[1];
    if side > 0.0 {
        dist2.sqrt()
    } else {
        0.0
    }
}
