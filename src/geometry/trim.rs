//! Trimmed regions: which points of a surface's (u, v) domain are kept.
//!
//! A region is given by closed loops of 2D NURBS curves ([`Curve`]) with
//! the material on their left (outer loops counter-clockwise, holes
//! clockwise); a point is inside by the nonzero winding rule, and a point
//! within `tol` of a curve (measured along u or along v) counts as inside,
//! so that faces sharing an edge overlap by a hair instead of cracking.
//!
//! Classification is against the true curves, not a polygon:
//! * Preprocessing: every curve is decomposed into rational Bézier pieces,
//!   and each piece is split (de Casteljau at the midpoint) until its
//!   control polygon is monotone in u and in v; with positive weights the
//!   piece is then monotone in both (variation diminishing), so a line
//!   `v = const` meets it at most once, at a point found by bisection.
//! * A uniform grid over the region's rectangle: each cell that no
//!   segment's control box (widened by `tol`) touches is wholly in or out,
//!   decided once at its centre; the other cells are boundary cells. Each
//!   grid row lists the segments whose box overlaps it.
//! * Query: the cell's state; in a boundary cell, the winding number of a
//!   ray from the point towards +u over the row's segments, with a
//!   half-open rule at segment ends (`v_min <= v < v_max`), so that a
//!   vertex shared by two segments is counted once and a tangency of the
//!   ray to a loop adds two opposite crossings or none.

use crate::error::{Error, Result};
use crate::geometry::curve::Curve;
use crate::geometry::knots::NB;
use glam::{DVec2, DVec3};

/// Most halvings of one Bézier piece while splitting it into monotone
/// segments (a piece still not monotone then is taken as it is: it is
/// shorter than 2^-40 of its curve's interval).
const MAX_SPLITS: u32 = 40;
/// Bisection steps of one crossing (far more than f64's resolution needs).
const MAX_BISECT: u32 = 80;
/// Fewest grid cells per direction of a trim that does not keep its whole
/// domain. Boundary cells answer by scanning segments, and the map keeps
/// fragments in them: a finer grid makes both rarer (a circular hole's
/// ring of boundary cells is half as wide at 64 cells as at 32). A trim
/// that keeps its whole domain ([`Trim::keeps_domain`]) keeps the coarse
/// grid of its segment count.
const MIN_GRID: usize = 64;

/// One monotone rational Bézier segment of a trim loop.
#[derive(Debug, Clone)]
struct Seg {
    /// Homogeneous control points `(w u, w v, w)`, `p + 1` of them.
    h: [DVec3; NB],
    p: usize,
    /// Box of the Euclidean control points (contains the segment).
    lo: DVec2,
    hi: DVec2,
    /// End points.
    a: DVec2,
    b: DVec2,
}

/// Where a segment lies against a point, along one axis.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Side {
    Greater,
    Less,
    On,
}

impl Seg {
    fn new(h: &[DVec3]) -> Seg {
        let mut a = [DVec3::ZERO; NB];
        a[..h.len()].copy_from_slice(h);
        let e = |k: usize| a[k].truncate() / a[k].z;
        let (mut lo, mut hi) = (e(0), e(0));
        for k in 1..h.len() {
            lo = lo.min(e(k));
            hi = hi.max(e(k));
        }
        Seg {
            h: a,
            p: h.len() - 1,
            lo,
            hi,
            a: e(0),
            b: e(h.len() - 1),
        }
    }

    /// The point at `t` in [0, 1] (de Casteljau on the homogeneous points).
    fn at(&self, t: f64) -> DVec2 {
        let mut b = self.h;
        for r in 1..=self.p {
            for k in 0..=self.p - r {
                b[k] = b[k] * (1.0 - t) + b[k + 1] * t;
            }
        }
        b[0].truncate() / b[0].z
    }

    /// The halves `[0, 1/2]` and `[1/2, 1]`.
    fn split(&self) -> (Seg, Seg) {
        let p = self.p;
        let mut tmp = self.h;
        let (mut l, mut r) = ([DVec3::ZERO; NB], [DVec3::ZERO; NB]);
        for k in 0..=p {
            l[k] = tmp[0];
            r[p - k] = tmp[p - k];
            for i in 0..p - k {
                tmp[i] = 0.5 * (tmp[i] + tmp[i + 1]);
            }
        }
        (Seg::new(&l[..=p]), Seg::new(&r[..=p]))
    }

    /// True if the control polygon is monotone in u and in v.
    fn monotone(&self) -> bool {
        let e = |k: usize| self.h[k].truncate() / self.h[k].z;
        let mono = |c: usize| {
            let (mut up, mut down) = (false, false);
            for k in 0..self.p {
                let d = e(k + 1)[c] - e(k)[c];
                up |= d > 0.0;
                down |= d < 0.0;
            }
            !(up && down)
        };
        mono(0) && mono(1)
    }

    /// Where the segment lies, along axis `o` (the other coordinate),
    /// where its coordinate `m` equals `val` (which must lie between the
    /// ends' `m` coordinates): beyond `other` by more than `tol`
    /// (`Greater`), before it (`Less`), or within `tol` (`On`).
    fn side(&self, m: usize, val: f64, other: f64, tol: f64) -> Side {
        let o = 1 - m;
        let rising = self.b[m] >= self.a[m];
        let (mut t0, mut t1) = (0.0, 1.0);
        let (mut c0, mut c1) = (self.a[o], self.b[o]);
        for _ in 0..MAX_BISECT {
            let (lo, hi) = (c0.min(c1), c0.max(c1));
            if lo > other + tol {
                return Side::Greater;
            }
            if hi < other - tol {
                return Side::Less;
            }
            if hi - lo <= 0.25 * tol {
                break;
            }
            let tm = 0.5 * (t0 + t1);
            let pm = self.at(tm);
            if (pm[m] < val) == rising {
                t0 = tm;
                c0 = pm[o];
            } else {
                t1 = tm;
                c1 = pm[o];
            }
        }
        let c = 0.5 * (c0 + c1);
        if (c - other).abs() <= tol {
            Side::On
        } else if c > other {
            Side::Greater
        } else {
            Side::Less
        }
    }
}

/// How a rectangle of the domain lies against the kept region.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RectClass {
    /// No point of it is kept.
    Out,
    /// Every point of it is kept.
    In,
    /// Some may be, some not.
    Mixed,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Cell {
    Out,
    In,
    Boundary,
}

/// The kept region of one trimmed surface.
#[derive(Debug, Clone)]
pub struct Trim {
    tol: f64,
    segs: Vec<Seg>,
    /// Grid rectangle and size.
    lo: DVec2,
    cell: DVec2,
    n: usize,
    cells: Vec<Cell>,
    /// Per grid row, the segments whose box (widened by `tol`) overlaps it.
    rows: Vec<Vec<u32>>,
    /// Per cell, the Chebyshev distance (in cells, at most 255) to the
    /// nearest cell that is not wholly outside (0 for those cells).
    reach: Vec<u8>,
    /// Summed-area tables, `(n + 1) x (n + 1)` row-major: the number of
    /// `In` cells and of `Boundary` cells in the cells `[0, i) x [0, j)`
    /// at `j * (n + 1) + i` ([`Trim::classify_rect`] in O(1)).
    sat_in: Vec<u32>,
    sat_bd: Vec<u32>,
    /// Bounds of the kept region: the curves' extremes.
    bounds: (DVec2, DVec2),
    /// The kept region holds the whole domain ([`Trim::keeps_domain`]).
    full: bool,
    /// Per boundary cell, true if every domain point in it is kept: the
    /// curves near it all run along the domain's edge ([`Trim::edge_cells`]).
    domain_in: Vec<bool>,
    /// The surface's domain `((u0, u1), (v0, v1))`.
    domain: ((f64, f64), (f64, f64)),
}

impl Trim {
    /// The region bounded by `loops` (each a closed chain of curves,
    /// consecutive curves meeting within `tol`), inside the rectangle
    /// `domain` = `((u0, u1), (v0, v1))`.
    pub fn try_new(
        domain: ((f64, f64), (f64, f64)),
        loops: &[Vec<Curve>],
        tol: f64,
    ) -> Result<Trim> {
        if !(tol.is_finite() && tol > 0.0) {
            return Err(Error::invalid(
                "tol",
                format!("must be finite and > 0, got {tol}"),
            ));
        }
        let ((u0, u1), (v0, v1)) = domain;
        if !(u0.is_finite()
            && u1.is_finite()
            && v0.is_finite()
            && v1.is_finite()
            && u1 > u0
            && v1 > v0)
        {
            return Err(Error::invalid(
                "domain",
                format!("must be a finite, non-empty rectangle, got {domain:?}"),
            ));
        }
        if loops.is_empty() {
            return Err(Error::invalid("loops", "at least one loop is needed"));
        }
        let mut segs = Vec::new();
        for (i, lp) in loops.iter().enumerate() {
            if lp.is_empty() {
                return Err(Error::invalid(format!("loops[{i}]"), "is empty"));
            }
            for (j, c) in lp.iter().enumerate() {
                let next = &lp[(j + 1) % lp.len()];
                let gap = (c.point(c.domain().1) - next.point(next.domain().0)).length();
                if !(gap <= tol) {
                    return Err(Error::invalid(
                        format!("loops[{i}]"),
                        format!(
                            "curve {j} ends {gap:.3e} from the start of curve {} (tolerance {tol:.3e})",
                            (j + 1) % lp.len()
                        ),
                    ));
                }
                for (h, _) in c.bezier_pieces() {
                    push_monotone(Seg::new(&h), 0, &mut segs);
                }
            }
        }
        if segs.len() > u32::MAX as usize {
            return Err(Error::invalid("loops", "too many curve segments"));
        }
        let (mut blo, mut bhi) = (DVec2::splat(f64::INFINITY), DVec2::splat(f64::NEG_INFINITY));
        for s in &segs {
            blo = blo.min(s.a).min(s.b);
            bhi = bhi.max(s.a).max(s.b);
        }
        // the grid covers the domain and every segment's widened box
        let (mut glo, mut ghi) = (DVec2::new(u0, v0), DVec2::new(u1, v1));
        for s in &segs {
            glo = glo.min(s.lo - tol);
            ghi = ghi.max(s.hi + tol);
        }
        // A loop along the domain's edge keeps the whole domain and needs
        // no fine grid; other trims get at least MIN_GRID cells a side.
        let h = edge_slack(domain, tol);
        let along = loops.len() == 1 && segs.iter().all(|s| on_domain_edge(s, domain, h));
        let n = ((4.0 * (segs.len() as f64).sqrt()).ceil() as usize).clamp(8, 128);
        let fine = n.max(MIN_GRID);
        let grid = |n: usize, segs: Vec<Seg>| {
            Trim::with_grid(tol, segs, glo, ghi, n, (blo, bhi), domain, along)
        };
        if !along {
            return Ok(grid(fine, segs));
        }
        let t = grid(n, segs.clone());
        // (an edge loop that does not wind about the centre, e.g. a sliver
        // along one edge, is a real trim)
        Ok(if t.full || n == fine {
            t
        } else {
            grid(fine, segs)
        })
    }

    /// The trim of monotone segments `segs` on an `n` x `n` grid over
    /// `[glo, ghi]` (see [`Trim::try_new`]).
    #[allow(clippy::too_many_arguments)]
    fn with_grid(
        tol: f64,
        segs: Vec<Seg>,
        glo: DVec2,
        ghi: DVec2,
        n: usize,
        bounds: (DVec2, DVec2),
        domain: ((f64, f64), (f64, f64)),
        along: bool,
    ) -> Trim {
        let cell = (ghi - glo) / n as f64;
        // split segments whose box spans more than a cell, so that few
        // cells are boundary cells (a long arc's box covers its inside)
        let mut fine = Vec::with_capacity(segs.len());
        for sg in segs {
            push_small(sg, cell, 0, &mut fine);
        }
        let segs = fine;
        let mut t = Trim {
            tol,
            segs,
            lo: glo,
            cell,
            n,
            cells: vec![Cell::Out; n * n],
            rows: vec![Vec::new(); n],
            reach: Vec::new(),
            sat_in: Vec::new(),
            sat_bd: Vec::new(),
            bounds,
            full: false,
            domain_in: Vec::new(),
            domain,
        };
        t.build_grid();
        t.reach = reach(&t.cells, n);
        t.sat_in = summed_area(&t.cells, n, Cell::In);
        t.sat_bd = summed_area(&t.cells, n, Cell::Boundary);
        t.full = along && t.winds_about_centre();
        t.domain_in = t.edge_cells();
        t
    }

    /// Per cell, true for a boundary cell whose every domain point is
    /// kept: every segment whose box (widened by the tolerance) meets the
    /// cell runs along the domain's edge (`on_domain_edge`), and a
    /// point of the cell farther than the edge slack `h` from the domain's
    /// edges has a nonzero winding number. The argument of `winds_about_centre` then holds in
    /// the cell: the part of the cell farther than `h` from the edges is
    /// convex and no curve enters it, and a point within `h` of one edge
    /// reaches it along its row within `2 h`, through no curve but the
    /// edge's (ON if it meets it); within `h` of a corner a point counts as
    /// kept. (The edge loop of a face with holes: its outer ring of cells.)
    fn edge_cells(&self) -> Vec<bool> {
        let n = self.n;
        let ((u0, u1), (v0, v1)) = self.domain;
        let h = edge_slack(self.domain, self.tol);
        let (a, b) = (DVec2::new(u0 + h, v0 + h), DVec2::new(u1 - h, v1 - h));
        let mut out = vec![false; n * n];
        if !(a.x < b.x && a.y < b.y) {
            return out;
        }
        let tol = self.tol;
        for j in 0..n {
            for i in 0..n {
                if self.cells[j * n + i] != Cell::Boundary {
                    continue;
                }
                let lo = self.lo + DVec2::new(i as f64, j as f64) * self.cell;
                let hi = lo + self.cell;
                let near = self.rows[j]
                    .iter()
                    .map(|&k| &self.segs[k as usize])
                    .filter(|s| s.lo.x - tol <= hi.x && s.hi.x + tol >= lo.x);
                if !near.clone().all(|s| on_domain_edge(s, self.domain, h)) {
                    continue;
                }
                // the cell's part away from the edges, and a point of it
                let (qa, qb) = (lo.max(a), hi.min(b));
                if !(qa.x < qb.x && qa.y < qb.y) {
                    continue;
                }
                let c = 0.5 * (qa + qb);
                let (_, row) = self.index(c);
                // its winding number, not ON: a point within the
                // tolerance of a curve says nothing of the cell's side
                // (and `winding_on` stops counting there)
                let (w, on) = self.winding_on(c.x, c.y, row);
                out[j * n + i] = row == j && !on && w != 0;
            }
        }
        out
    }

    /// For a single loop whose every segment lies within `h` of one edge
    /// of the domain, within that edge's extent (`on_domain_edge`; `h` is
    /// [`edge_slack`], `1e-9` of the domain's extent, the rounding of a
    /// parameter curve along an iso line, and at most a quarter of the
    /// tolerance): true if the loop winds about the domain's centre, so
    /// that it runs along the domain's edge as the natural boundary of a
    /// face does.
    ///
    /// Then every point of the domain is kept. A point farther than `h`
    /// from every edge lies in the open inner rectangle, which no curve
    /// enters, so its winding number is the centre's. A point `p` nearer
    /// to one edge only, say the left one, is joined to the inner
    /// rectangle by a path along its row of length below `2 h` that
    /// meets the curve only in the left edge's band: if it meets it, the
    /// crossing is within `2 h` of `p` along u and `p` is ON (within the
    /// tolerance); if not, `p` has the inner winding number. Within `h`
    /// of a corner, where the loop turns within `2 h` of `p` (Euclidean)
    /// but perhaps on no row or column of `p`, the point is counted as
    /// kept ([`Trim::contains`]): it is ON in distance, if not along an
    /// axis.
    fn winds_about_centre(&self) -> bool {
        let ((u0, u1), (v0, v1)) = self.domain;
        let h = edge_slack(self.domain, self.tol);
        let (uc, vc) = (0.5 * (u0 + u1), 0.5 * (v0 + v1));
        if !(u1 - u0 > 4.0 * h && v1 - v0 > 4.0 * h) {
            return false;
        }
        // the winding number itself (`winding_on` stops counting at ON)
        let (w, on) = self.winding_on(uc, vc, self.index(DVec2::new(uc, vc)).1);
        !on && w != 0
    }

    /// True if the kept region holds every point of the domain (a loop
    /// along the domain's edge, see `Trim::winds_about_centre`): such a trim
    /// rejects no root, so a scene treats its surface as untrimmed.
    pub fn keeps_domain(&self) -> bool {
        self.full
    }

    fn build_grid(&mut self) {
        let n = self.n;
        for (k, s) in self.segs.iter().enumerate() {
            let (i0, j0) = self.index(s.lo - self.tol);
            let (i1, j1) = self.index(s.hi + self.tol);
            for j in j0..=j1 {
                self.rows[j].push(k as u32);
                for i in i0..=i1 {
                    self.cells[j * n + i] = Cell::Boundary;
                }
            }
        }
        // Two neighbouring cells of a row that no segment's box touches
        // share an edge no curve crosses: they are both in or both out. So
        // one exact query per run of such cells decides the whole run.
        for j in 0..n {
            let mut run: Option<Cell> = None;
            for i in 0..n {
                if self.cells[j * n + i] == Cell::Boundary {
                    run = None;
                    continue;
                }
                let state = *run.get_or_insert_with(|| {
                    let c = self.lo + (DVec2::new(i as f64, j as f64) + 0.5) * self.cell;
                    if self.exact(c.x, c.y, j) {
                        Cell::In
                    } else {
                        Cell::Out
                    }
                });
                self.cells[j * n + i] = state;
            }
        }
    }

    /// Grid cell `(column, row)` of a point (clamped to the grid).
    #[inline]
    fn index(&self, p: DVec2) -> (usize, usize) {
        let q = (p - self.lo) / self.cell;
        // truncation is the floor for x >= 0 (and NaN goes to 0 as
        // before): no libm call on the baseline x86-64 target
        let c = |x: f64| (x.max(0.0) as usize).min(self.n - 1);
        (c(q.x), c(q.y))
    }

    /// True if `(u, v)` lies in the grid's rectangle.
    #[inline]
    fn in_grid(&self, u: f64, v: f64) -> bool {
        let hi = self.lo + self.cell * self.n as f64;
        u >= self.lo.x && u <= hi.x && v >= self.lo.y && v <= hi.y
    }

    /// Winding number of the loops about `(u, v)` and whether the point
    /// lies within `tol` of a curve, over the segments of grid row `row`.
    fn winding_on(&self, u: f64, v: f64, row: usize) -> (i32, bool) {
        let tol = self.tol;
        let mut w = 0;
        for &k in &self.rows[row] {
            let s = &self.segs[k as usize];
            let (vmin, vmax) = (s.a.y.min(s.b.y), s.a.y.max(s.b.y));
            if v >= vmin && v <= vmax && u <= s.hi.x + tol {
                // the ray towards +u meets the segment at most once
                match s.side(1, v, u, tol) {
                    Side::On => return (w, true),
                    Side::Greater if v < vmax => w += if s.b.y > s.a.y { 1 } else { -1 },
                    _ => {}
                }
            }
            let near =
                u >= s.lo.x - tol && u <= s.hi.x + tol && v >= s.lo.y - tol && v <= s.hi.y + tol;
            let (umin, umax) = (s.a.x.min(s.b.x), s.a.x.max(s.b.x));
            if near && u >= umin && u <= umax && s.side(0, u, v, tol) == Side::On {
                return (w, true);
            }
        }
        (w, false)
    }

    /// Exact classification (no grid cell state) over grid row `row`.
    fn exact(&self, u: f64, v: f64, row: usize) -> bool {
        let (w, on) = self.winding_on(u, v, row);
        on || w != 0
    }

    /// True if the point `(u, v)` is kept.
    #[inline]
    pub fn contains(&self, u: f64, v: f64) -> bool {
        if self.full {
            let ((u0, u1), (v0, v1)) = self.domain;
            if u >= u0 && u <= u1 && v >= v0 && v <= v1 {
                return true; // see `winds_about_centre`
            }
        }
        if !self.in_grid(u, v) {
            return false;
        }
        let (i, j) = self.index(DVec2::new(u, v));
        match self.cells[j * self.n + i] {
            Cell::In => true,
            Cell::Out => false,
            Cell::Boundary => {
                let ((u0, u1), (v0, v1)) = self.domain;
                let in_domain = u >= u0 && u <= u1 && v >= v0 && v <= v1;
                (in_domain && self.domain_in[j * self.n + i]) || self.exact(u, v, j)
            }
        }
    }

    /// Winding number of the loops about `(u, v)` (0 outside every loop).
    pub fn winding(&self, u: f64, v: f64) -> i32 {
        if !self.in_grid(u, v) {
            return 0;
        }
        let (_, j) = self.index(DVec2::new(u, v));
        self.winding_on(u, v, j).0
    }

    /// True if `(u, v)` may lie within `margin` (in u and in v) of the kept
    /// region: false only where every grid cell within that distance is
    /// wholly outside (a conservative test for the prior map's fragments).
    #[inline]
    pub fn near(&self, u: f64, v: f64, margin: f64) -> bool {
        if !(margin.is_finite() && u.is_finite() && v.is_finite()) {
            return true;
        }
        if !self.in_grid(u, v) {
            // beyond the grid every kept point is farther than the grid's edge
            let hi = self.lo + self.cell * self.n as f64;
            let gap = (self.lo.x - u)
                .max(u - hi.x)
                .max(self.lo.y - v)
                .max(v - hi.y);
            return gap <= margin;
        }
        let (i, j) = self.index(DVec2::new(u, v));
        let d = self.reach[j * self.n + i];
        // a cell d cells away (Chebyshev) is at least d - 1 cells away in u or v
        d == 0 || (d as f64 - 1.0) * self.cell.x.min(self.cell.y) <= margin
    }

    /// True if every point of the rectangle `[u0, u1] x [v0, v1]` passes
    /// [`Trim::near`] (with any margin): the rectangle lies in the grid and
    /// meets no cell wholly outside the region.
    pub fn near_all(&self, u0: f64, u1: f64, v0: f64, v1: f64) -> bool {
        let in_grid = self.in_grid(u0, v0) && self.in_grid(u1, v1) && u0 <= u1 && v0 <= v1;
        in_grid
            && self
                .block(u0, u1, v0, v1)
                .is_some_and(|(cells, n_in, n_bd)| n_in + n_bd == cells)
    }

    /// How the rectangle `[u0, u1] x [v0, v1]` lies against the region,
    /// by the grid cells it overlaps.
    pub fn classify_rect(&self, u0: f64, u1: f64, v0: f64, v1: f64) -> RectClass {
        let hi = self.lo + self.cell * self.n as f64;
        if u1 < self.lo.x || u0 > hi.x || v1 < self.lo.y || v0 > hi.y {
            return RectClass::Out;
        }
        let outside_grid = u0 < self.lo.x || u1 > hi.x || v0 < self.lo.y || v1 > hi.y;
        let Some((cells, n_in, n_bd)) = self.block(u0, u1, v0, v1) else {
            return RectClass::Out;
        };
        let any_out = outside_grid || n_in + n_bd < cells;
        if n_bd > 0 || (n_in > 0 && any_out) {
            RectClass::Mixed
        } else if n_in > 0 {
            RectClass::In
        } else {
            RectClass::Out
        }
    }

    /// The block of grid cells the rectangle `[u0, u1] x [v0, v1]` overlaps
    /// (clamped to the grid): its number of cells, of `In` cells and of
    /// `Boundary` cells, in O(1) from the summed-area tables; `None` if the
    /// clamped corners are in the wrong order.
    fn block(&self, u0: f64, u1: f64, v0: f64, v1: f64) -> Option<(usize, usize, usize)> {
        let (i0, j0) = self.index(DVec2::new(u0, v0));
        let (i1, j1) = self.index(DVec2::new(u1, v1));
        if i1 < i0 || j1 < j0 {
            return None;
        }
        let w = self.n + 1;
        let count = |s: &[u32]| {
            let (i1, j1) = (i1 + 1, j1 + 1);
            (s[j1 * w + i1] + s[j0 * w + i0] - s[j0 * w + i1] - s[j1 * w + i0]) as usize
        };
        let cells = (i1 + 1 - i0) * (j1 + 1 - j0);
        Some((cells, count(&self.sat_in), count(&self.sat_bd)))
    }

    /// Bounds `((u0, u1), (v0, v1))` of the kept region (the curves' extremes).
    pub fn bounds(&self) -> ((f64, f64), (f64, f64)) {
        let (a, b) = self.bounds;
        ((a.x, b.x), (a.y, b.y))
    }
    /// The ON tolerance.
    pub fn tol(&self) -> f64 {
        self.tol
    }
    /// Number of monotone Bézier segments.
    pub fn n_segments(&self) -> usize {
        self.segs.len()
    }
}

/// How far a curve along an edge of `domain` may stray from it: `1e-9` of
/// the domain's extent, at most a quarter of the tolerance `tol`.
fn edge_slack(domain: ((f64, f64), (f64, f64)), tol: f64) -> f64 {
    let ((u0, u1), (v0, v1)) = domain;
    (1e-9 * ((u1 - u0) + (v1 - v0))).min(0.25 * tol)
}

/// True if segment `s` lies within `h` of one edge of `domain`, within
/// that edge's extent.
fn on_domain_edge(s: &Seg, domain: ((f64, f64), (f64, f64)), h: f64) -> bool {
    let ((u0, u1), (v0, v1)) = domain;
    let within = |x: f64, a: f64| (x - a).abs() <= h;
    let in_u = s.lo.x >= u0 - h && s.hi.x <= u1 + h;
    let in_v = s.lo.y >= v0 - h && s.hi.y <= v1 + h;
    in_u && in_v
        && ((within(s.lo.x, u0) && within(s.hi.x, u0))
            || (within(s.lo.x, u1) && within(s.hi.x, u1))
            || (within(s.lo.y, v0) && within(s.hi.y, v0))
            || (within(s.lo.y, v1) && within(s.hi.y, v1)))
}

/// Chebyshev distance transform of the cells that are not wholly outside
/// (two chamfer passes with unit weights, exact for the Chebyshev metric),
/// capped at 255.
/// Summed-area table of the cells equal to `kind` (see `Trim::sat_in`).
fn summed_area(cells: &[Cell], n: usize, kind: Cell) -> Vec<u32> {
    let w = n + 1;
    let mut s = vec![0u32; w * w];
    for j in 0..n {
        let mut row = 0u32;
        for i in 0..n {
            row += (cells[j * n + i] == kind) as u32;
            s[(j + 1) * w + i + 1] = s[j * w + i + 1] + row;
        }
    }
    s
}

fn reach(cells: &[Cell], n: usize) -> Vec<u8> {
    let mut d: Vec<u16> = cells
        .iter()
        .map(|c| if *c == Cell::Out { 255 } else { 0 })
        .collect();
    for j in 0..n {
        for i in 0..n {
            let mut m = d[j * n + i];
            for (di, dj) in [(-1isize, 0isize), (-1, -1), (0, -1), (1, -1)] {
                let (a, b) = (i as isize + di, j as isize + dj);
                if a >= 0 && b >= 0 && (a as usize) < n {
                    m = m.min(d[b as usize * n + a as usize] + 1);
                }
            }
            d[j * n + i] = m;
        }
    }
    for j in (0..n).rev() {
        for i in (0..n).rev() {
            let mut m = d[j * n + i];
            for (di, dj) in [(1isize, 0isize), (1, 1), (0, 1), (-1, 1)] {
                let (a, b) = (i as isize + di, j as isize + dj);
                if a >= 0 && (b as usize) < n && (a as usize) < n {
                    m = m.min(d[b as usize * n + a as usize] + 1);
                }
            }
            d[j * n + i] = m;
        }
    }
    d.into_iter().map(|x| x.min(255) as u8).collect()
}

/// Split `s` until its box spans at most one grid cell in u and in v (at
/// most [`MAX_SPLITS`] halvings) and push the pieces in order.
fn push_small(s: Seg, cell: DVec2, depth: u32, out: &mut Vec<Seg>) {
    let size = s.hi - s.lo;
    if (size.x <= cell.x && size.y <= cell.y) || depth >= MAX_SPLITS {
        out.push(s);
        return;
    }
    let (a, b) = s.split();
    push_small(a, cell, depth + 1, out);
    push_small(b, cell, depth + 1, out);
}

/// Split `s` until monotone in u and v and push the pieces in order.
fn push_monotone(s: Seg, depth: u32, out: &mut Vec<Seg>) {
    if s.monotone() || depth >= MAX_SPLITS {
        out.push(s);
        return;
    }
    let (a, b) = s.split();
    push_monotone(a, depth + 1, out);
    push_monotone(b, depth + 1, out);
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::curve::tests::circle;

    fn square() -> Curve {
        Curve::polyline(vec![
            DVec2::new(0., 0.),
            DVec2::new(1., 0.),
            DVec2::new(1., 1.),
            DVec2::new(0., 1.),
            DVec2::new(0., 0.),
        ])
        .unwrap()
    }

    #[test]
    fn a_loop_along_the_domain_edge_keeps_the_domain() {
        let unit = ((0.0, 1.0), (0.0, 1.0));
        let full = Trim::try_new(unit, &[vec![square()]], 1e-9).unwrap();
        assert!(full.keeps_domain());
        // every point of the domain, its edges and corners included, is
        // kept; points outside it by more than the tolerance are not
        let ts: Vec<f64> = (0..=64).map(|k| k as f64 / 64.0).collect();
        for &u in &ts {
            for &v in &ts {
                assert!(full.contains(u, v), "({u}, {v})");
            }
        }
        assert!(!full.contains(-1e-6, 0.5) && !full.contains(0.5, 1.0 + 1e-6));
        // a loop inset by 1e-6 (a thousand tolerances) is a real trim
        let inset = Curve::polyline(vec![
            DVec2::new(1e-6, 1e-6),
            DVec2::new(1.0 - 1e-6, 1e-6),
            DVec2::new(1.0 - 1e-6, 1.0 - 1e-6),
            DVec2::new(1e-6, 1.0 - 1e-6),
            DVec2::new(1e-6, 1e-6),
        ])
        .unwrap();
        let t = Trim::try_new(unit, &[vec![inset]], 1e-9).unwrap();
        assert!(!t.keeps_domain() && !t.contains(0.0, 0.5) && t.contains(0.5, 0.5));
        // the edge loop with a hole, and the edge loop run the wrong way
        // round inside a larger domain, are real trims too
        let hole = circle(DVec2::new(0.5, 0.5), 0.2, false);
        let t = Trim::try_new(unit, &[vec![square()], vec![hole]], 1e-9).unwrap();
        assert!(!t.keeps_domain() && !t.contains(0.5, 0.5));
        // its outer ring of boundary cells keeps its domain points in O(1),
        // the domain's edges and corners included
        assert!(t.domain_in.iter().filter(|&&x| x).count() >= 4 * (t.n - 2));
        for &s in &ts {
            for (u, v) in [(s, 0.0), (s, 1.0), (0.0, s), (1.0, s)] {
                assert!(t.contains(u, v), "({u}, {v})");
            }
        }
        // a sliver loop along the left edge, inside its band, keeps
        // nothing of the domain's inside
        let sliver = Curve::polyline(vec![
            DVec2::new(0.0, 0.2),
            DVec2::new(1e-12, 0.2),
            DVec2::new(1e-12, 0.8),
            DVec2::new(0.0, 0.8),
            DVec2::new(0.0, 0.2),
        ])
        .unwrap();
        let t = Trim::try_new(unit, &[vec![sliver]], 1e-9).unwrap();
        assert!(!t.keeps_domain() && !t.domain_in.iter().any(|&x| x));
        assert!(!t.contains(0.5, 0.5) && !t.contains(0.01, 0.5));
        let big = ((0.0, 2.0), (0.0, 2.0));
        let t = Trim::try_new(big, &[vec![square()]], 1e-9).unwrap();
        assert!(!t.keeps_domain() && !t.contains(1.5, 1.5));
    }

    #[test]
    fn square_with_a_circular_hole_is_exact_away_from_the_curves() {
        let c = DVec2::new(0.4, 0.55);
        let t = Trim::try_new(
            ((0., 1.), (0., 1.)),
            &[vec![square()], vec![circle(c, 0.25, false)]],
            1e-12,
        )
        .unwrap();
        let mut n = 0;
        for i in 0..200 {
            for j in 0..200 {
                let p = DVec2::new((i as f64 + 0.37) / 200.0, (j as f64 + 0.61) / 200.0);
                let d = (p - c).length() - 0.25;
                // exact away from the curves: a margin far above rounding
                if d.abs() < 1e-9 || p.x < 1e-9 || p.y < 1e-9 {
                    continue;
                }
                assert_eq!(t.contains(p.x, p.y), d > 0.0, "{p:?}");
                assert_eq!(t.winding(p.x, p.y), (d > 0.0) as i32, "{p:?}");
                n += 1;
            }
        }
        assert!(n > 39_000);
        // ON counts as IN: a point within tol of the circle, inside the hole
        let on = c + DVec2::new(0.25 - 5e-13, 0.0);
        assert!(t.contains(on.x, on.y));
        assert!(!t.contains(c.x, c.y));
        assert!(!t.contains(1.5, 0.5) && !t.contains(-0.1, 0.5));
        assert_eq!(t.classify_rect(0.35, 0.45, 0.5, 0.6), RectClass::Out);
        assert_eq!(t.classify_rect(0.75, 0.8, 0.15, 0.2), RectClass::In);
        assert_eq!(t.classify_rect(0.0, 1.0, 0.0, 1.0), RectClass::Mixed);
        // near: the hole's centre is far from the kept region for a small
        // margin, near for a margin reaching the circle
        assert!(!t.near(c.x, c.y, 0.01));
        assert!(t.near(c.x, c.y, 0.26));
        assert!(t.near(0.9, 0.1, 0.0));
        let ((a, b), (e, f)) = t.bounds();
        assert_eq!((a, b, e, f), (0.0, 1.0, 0.0, 1.0));
    }

    /// The summed-area classification against a walk over the cells of
    /// the rectangle, on many rectangles (inside, across and beyond the grid).
    #[test]
    fn classify_rect_matches_a_walk_over_its_cells() {
        let t = Trim::try_new(
            ((0., 1.), (0., 1.)),
            &[
                vec![square()],
                vec![circle(DVec2::new(0.4, 0.55), 0.25, false)],
            ],
            1e-12,
        )
        .unwrap();
        let walk = |u0: f64, u1: f64, v0: f64, v1: f64| {
            let hi = t.lo + t.cell * t.n as f64;
            if u1 < t.lo.x || u0 > hi.x || v1 < t.lo.y || v0 > hi.y {
                return RectClass::Out;
            }
            let (i0, j0) = t.index(DVec2::new(u0, v0));
            let (i1, j1) = t.index(DVec2::new(u1, v1));
            let (mut any_in, mut any_out) =
                (false, u0 < t.lo.x || u1 > hi.x || v0 < t.lo.y || v1 > hi.y);
            for j in j0..=j1 {
                for i in i0..=i1 {
                    match t.cells[j * t.n + i] {
                        Cell::In => any_in = true,
                        Cell::Out => any_out = true,
                        Cell::Boundary => return RectClass::Mixed,
                    }
                }
            }
            match (any_in, any_out) {
                (true, true) => RectClass::Mixed,
                (true, false) => RectClass::In,
                _ => RectClass::Out,
            }
        };
        let mut uniform = crate::geometry::surface::fixtures::uniform();
        let mut rnd = || uniform() * 1.4 - 0.2;
        let mut kinds = [0usize; 3];
        for _ in 0..20_000 {
            let (a, b, c, d) = (rnd(), rnd(), rnd(), rnd());
            let s = 0.02 + 0.3 * (rnd() + 0.2);
            let (u0, v0) = (a.min(b), c.min(d));
            let (u1, v1) = (u0 + s * (a - b).abs(), v0 + s * (c - d).abs());
            let k = t.classify_rect(u0, u1, v0, v1);
            assert_eq!(k, walk(u0, u1, v0, v1), "{u0} {u1} {v0} {v1}");
            kinds[k as usize] += 1;
        }
        // every class occurs (the test exercises all three)
        assert!(kinds.iter().all(|&k| k > 100), "{kinds:?}");
    }

    #[test]
    fn a_disk_keeps_its_inside_and_its_bounds_are_tight() {
        let c = DVec2::new(0.5, 0.5);
        let t = Trim::try_new(((0., 1.), (0., 1.)), &[vec![circle(c, 0.3, true)]], 1e-12).unwrap();
        assert!(t.contains(0.5, 0.5) && !t.contains(0.1, 0.1) && !t.contains(0.5, 0.85));
        let ((a, b), (e, f)) = t.bounds();
        // the circle's extremes are Bézier end points of monotone pieces
        for (x, y) in [(a, 0.2), (b, 0.8), (e, 0.2), (f, 0.8)] {
            assert!((x - y).abs() < 1e-15, "{x} {y}");
        }
        // a clockwise loop winds -1 about its inside (a hole's sense)
        let cw =
            Trim::try_new(((0., 1.), (0., 1.)), &[vec![circle(c, 0.3, false)]], 1e-12).unwrap();
        assert_eq!(cw.winding(0.5, 0.5), -1);
        assert_eq!(cw.winding(0.1, 0.1), 0);
    }

    #[test]
    fn open_loops_and_bad_arguments_are_refused() {
        let open = Curve::polyline(vec![DVec2::ZERO, DVec2::X, DVec2::ONE]).unwrap();
        let e =
            Trim::try_new(((0., 1.), (0., 1.)), &[vec![square()], vec![open]], 1e-9).unwrap_err();
        assert!(e.to_string().starts_with("loops[1]"), "{e}");
        assert!(Trim::try_new(((0., 1.), (0., 1.)), &[vec![square()]], 0.0).is_err());
        assert!(Trim::try_new(((0., 1.), (0., 1.)), &[], 1e-9).is_err());
        assert!(Trim::try_new(((1., 0.), (0., 1.)), &[vec![square()]], 1e-9).is_err());
    }
}
