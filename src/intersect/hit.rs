//! What every intersector returns per ray, shared by the prior-map renderer
//! and the Martin baseline: a [`Hit`] per ray (phase 1: nearest t, surface,
//! (u, v)), then optional outputs (position, normal) computed for the final
//! hits only (phase 2), as chosen by [`Outputs`].

use crate::error::{Error, Result};
use crate::scene::Scene;
use std::mem::MaybeUninit;

/// Per-ray outcome. The numeric values are part of the public API
/// (`nurbsray.Status` mirrors them).
#[repr(u8)]
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Status {
    /// Converged onto a surface inside its domain: a hit.
    Converged = 0,
    /// No candidate surface for this ray (no map entry / no box hit).
    NoSeed = 1,
    /// The iteration diverged (residual grew, singular Jacobian, NaN).
    Diverged = 2,
    /// The iteration left the parameter domain (or the sub-patch interval).
    LeftDomain = 3,
    /// `max_iter` reached without meeting the tolerance.
    MaxIter = 4,
    /// Converged to a point behind the eye (w <= 0 or t <= 0).
    BehindEye = 5,
    /// Converged to a point beyond the far limit.
    BeyondFar = 6,
    /// A part of a surface in front of the other candidates could be
    /// neither excluded nor solved by the certified subdivision search
    /// (its limits were reached): a farther hit is withheld rather than
    /// reported as the nearest.
    Unresolved = 7,
}

impl Status {
    /// Every status, in numeric order.
    pub const ALL: [Status; 8] = [
        Status::Converged,
        Status::NoSeed,
        Status::Diverged,
        Status::LeftDomain,
        Status::MaxIter,
        Status::BehindEye,
        Status::BeyondFar,
        Status::Unresolved,
    ];
    /// Lower-case name (used in statistics).
    pub fn name(self) -> &'static str {
        match self {
            Status::Converged => "converged",
            Status::NoSeed => "no_seed",
            Status::Diverged => "diverged",
            Status::LeftDomain => "left_domain",
            Status::MaxIter => "max_iter",
            Status::BehindEye => "behind_eye",
            Status::BeyondFar => "beyond_far",
            Status::Unresolved => "unresolved",
        }
    }
}

/// Phase-1 result of one ray.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Hit {
    /// Distance along the ray (unit direction); `inf` unless converged.
    pub t: f64,
    /// Surface index, -1 unless converged.
    pub surface: i32,
    /// Parameters of the hit (meaningful only when converged).
    pub u: f64,
    pub v: f64,
    /// Newton iterations spent on this ray (all candidates together).
    pub iterations: u32,
    /// Outcome.
    pub status: Status,
    /// Final residual (pixels for the prior map, scene units for Martin).
    pub residual: f64,
}

impl Hit {
    /// A ray that hit nothing, with the reason.
    pub const fn miss(status: Status, iterations: u32) -> Self {
        Hit {
            t: f64::INFINITY,
            surface: -1,
            u: f64::NAN,
            v: f64::NAN,
            iterations,
            status,
            residual: f64::NAN,
        }
    }
    /// True if this is an accepted hit.
    #[inline]
    pub fn is_hit(&self) -> bool {
        self.status == Status::Converged
    }
}

/// Which per-ray outputs to produce (Mitsuba-style flags). Outputs not
/// asked for are neither computed nor allocated.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Outputs(pub u32);

impl Outputs {
    pub const T: Outputs = Outputs(1);
    pub const SURFACE: Outputs = Outputs(2);
    pub const UV: Outputs = Outputs(4);
    pub const POSITION: Outputs = Outputs(8);
    pub const NORMAL: Outputs = Outputs(16);
    pub const ITERATIONS: Outputs = Outputs(32);
    pub const STATUS: Outputs = Outputs(64);
    pub const RESIDUAL: Outputs = Outputs(128);
    /// Names accepted by [`Outputs::parse`], in flag order.
    pub const NAMES: [&'static str; 8] = [
        "t",
        "surface",
        "uv",
        "position",
        "normal",
        "iterations",
        "status",
        "residual",
    ];

    /// True if all flags of `o` are set.
    #[inline]
    pub fn has(self, o: Outputs) -> bool {
        self.0 & o.0 == o.0
    }
    /// Parse a list of output names (e.g. `["t", "normal"]`).
    pub fn parse<S: AsRef<str>>(names: &[S]) -> Result<Outputs> {
        let mut f = 0;
        for n in names {
            let n = n.as_ref();
            match Self::NAMES.iter().position(|&x| x == n) {
                Some(i) => f |= 1 << i,
                None => {
                    return Err(Error::invalid(
                        "outputs",
                        format!("unknown output {n:?}; choose from {:?}", Self::NAMES),
                    ))
                }
            }
        }
        Ok(Outputs(f))
    }
}

/// Rays per job of [`HitArrays::build`]: large enough that a job's
/// bookkeeping (its 2 KiB histogram) is negligible, small enough that two
/// cores share a frame's few hundred jobs evenly.
const CHUNK: usize = 2048;

/// What the statistics of every intersector need of a batch of hits: the number of
/// rays, the count per [`Status`], the iterations in total and their
/// histogram (entry `k`: rays that spent `min(iterations, 255) = k`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct HitSummary {
    pub rays: usize,
    pub counts: [usize; Status::ALL.len()],
    pub total_iterations: u64,
    pub histogram: [u64; 256],
}

impl HitSummary {
    const EMPTY: HitSummary = HitSummary {
        rays: 0,
        counts: [0; Status::ALL.len()],
        total_iterations: 0,
        histogram: [0; 256],
    };

    #[inline]
    fn add(&mut self, h: &Hit) {
        self.rays += 1;
        self.counts[h.status as usize] += 1;
        self.total_iterations += h.iterations as u64;
        self.histogram[(h.iterations as usize).min(255)] += 1;
    }

    /// The summary of `hits` (one serial pass; [`HitArrays::build`] sums it
    /// in parallel with the arrays).
    pub fn of(hits: &[Hit]) -> HitSummary {
        let mut sum = HitSummary::EMPTY;
        hits.iter().for_each(|h| sum.add(h));
        sum
    }

    /// Sums of integers: the same whatever the order of the merges.
    fn merge(mut self, o: &HitSummary) -> HitSummary {
        self.rays += o.rays;
        for (a, b) in self.counts.iter_mut().zip(o.counts) {
            *a += b;
        }
        self.total_iterations += o.total_iterations;
        for (a, b) in self.histogram.iter_mut().zip(o.histogram) {
            *a += b;
        }
        self
    }

    /// Accepted hits.
    pub fn hits(&self) -> usize {
        self.counts[Status::Converged as usize]
    }

    /// Mean iterations over all rays (0 for no rays).
    pub fn mean_iterations(&self) -> f64 {
        if self.rays > 0 {
            self.total_iterations as f64 / self.rays as f64
        } else {
            0.0
        }
    }

    /// The histogram without its trailing zeros (at least one entry).
    pub fn histogram_trimmed(&self) -> &[u64] {
        let n = self
            .histogram
            .iter()
            .rposition(|&c| c != 0)
            .map_or(1, |k| k + 1);
        &self.histogram[..n]
    }
}

/// The per-ray output arrays of a batch of hits, row-major, flat (`uv`
/// holds 2 values per ray, `position` and `normal` 3): each empty unless
/// asked for by the [`Outputs`]; and the [`HitSummary`], always.
///
/// Misses have `uv`, `position` and `normal` NaN; `iterations` saturates
/// at 255; `status` is the [`Status`] as `u8`.
#[derive(Debug, Clone, PartialEq)]
pub struct HitArrays {
    pub t: Vec<f64>,
    pub surface: Vec<i32>,
    pub uv: Vec<f64>,
    pub position: Vec<f64>,
    pub normal: Vec<f64>,
    pub iterations: Vec<u8>,
    pub status: Vec<u8>,
    pub residual: Vec<f64>,
    pub summary: HitSummary,
}

/// One job of [`HitArrays::build`]: a run of hits and the matching runs of
/// the output arrays, not yet written (empty runs for outputs not asked
/// for). [`Job::run`] writes every element of every non-empty run.
struct Job<'a> {
    hits: &'a [Hit],
    t: &'a mut [MaybeUninit<f64>],
    surface: &'a mut [MaybeUninit<i32>],
    uv: &'a mut [MaybeUninit<f64>],
    position: &'a mut [MaybeUninit<f64>],
    normal: &'a mut [MaybeUninit<f64>],
    iterations: &'a mut [MaybeUninit<u8>],
    status: &'a mut [MaybeUninit<u8>],
    residual: &'a mut [MaybeUninit<f64>],
}

/// Write `f(h)` (or `k` NaNs for a miss) for each hit into its `k` slots.
#[inline(always)]
fn put_hits<const K: usize>(
    out: &mut [MaybeUninit<f64>],
    hits: &[Hit],
    f: impl Fn(&Hit) -> [f64; K],
) {
    for (o, h) in out.chunks_exact_mut(K).zip(hits) {
        let v = if h.is_hit() { f(h) } else { [f64::NAN; K] };
        for (o, x) in o.iter_mut().zip(v) {
            o.write(x);
        }
    }
}

/// Write `f(h)` for each hit into its slot.
#[inline(always)]
fn put<T>(out: &mut [MaybeUninit<T>], hits: &[Hit], f: impl Fn(&Hit) -> T) {
    for (o, h) in out.iter_mut().zip(hits) {
        o.write(f(h));
    }
}

impl Job<'_> {
    /// Fill this job's runs (every element of each non-empty one: a run
    /// holds `k` slots per hit), one array at a time over the job's hits
    /// (which stay in cache); its summary.
    fn run(self, scene: &Scene) -> HitSummary {
        let surf = scene.surfaces();
        let hits = self.hits;
        let sum = HitSummary::of(hits);
        put(self.t, hits, |h| h.t);
        put(self.surface, hits, |h| h.surface);
        put_hits(self.uv, hits, |h| [h.u, h.v]);
        put_hits(self.position, hits, |h| {
            surf[h.surface as usize].point(h.u, h.v).to_array()
        });
        put_hits(self.normal, hits, |h| {
            surf[h.surface as usize].normal(h.u, h.v).to_array()
        });
        put(self.iterations, hits, |h| h.iterations.min(255) as u8);
        put(self.status, hits, |h| h.status as u8);
        put(self.residual, hits, |h| h.residual);
        sum
    }
}

/// An output array of `len` elements being built: allocated, not yet
/// written (its elements are written once each by the jobs, in parallel,
/// so that no thread first zeroes or page-faults the whole of it).
struct Buffer<T> {
    v: Vec<T>,
    len: usize,
}

impl<T> Buffer<T> {
    /// `n` rays with `k` values each if `flag` is asked for, else empty.
    fn new(outputs: Outputs, flag: Outputs, n: usize, k: usize) -> Self {
        let len = if outputs.has(flag) { n * k } else { 0 };
        Buffer {
            v: Vec::with_capacity(len),
            len,
        }
    }

    /// The `len` unwritten elements cut into `jobs` runs of `per` (the last
    /// one shorter), or `jobs` empty runs if `len` is 0.
    fn runs(&mut self, per: usize, jobs: usize) -> std::vec::IntoIter<&mut [MaybeUninit<T>]> {
        let spare = &mut self.v.spare_capacity_mut()[..self.len];
        let r: Vec<_> = if spare.is_empty() {
            (0..jobs)
                .map(|_| <&mut [MaybeUninit<T>]>::default())
                .collect()
        } else {
            spare.chunks_mut(per).collect()
        };
        r.into_iter()
    }

    /// The array, its `len` elements declared written.
    ///
    /// # Safety
    /// Every one of them must have been written.
    unsafe fn assume_written(mut self) -> Vec<T> {
        // SAFETY: `len <= capacity` (allocated by `new`) and, by the
        // caller's contract, the first `len` elements are initialised.
        unsafe { self.v.set_len(self.len) };
        self.v
    }
}

impl HitArrays {
    /// Phase 2: every asked-for array and the summary in one parallel pass
    /// over the hits (on the current rayon pool). Positions and normals are
    /// evaluated for accepted hits only, each at its own `(u, v)`
    /// ([`Surface::point`](crate::geometry::surface::Surface::point),
    /// [`Surface::normal`](crate::geometry::surface::Surface::normal)); every element
    /// depends on its own hit only and the summary is a sum of integers, so
    /// the result is bitwise the same for any thread count.
    pub fn build(scene: &Scene, hits: &[Hit], outputs: Outputs) -> HitArrays {
        use rayon::prelude::*;
        let n = hits.len();
        let mut t = Buffer::new(outputs, Outputs::T, n, 1);
        let mut surface = Buffer::new(outputs, Outputs::SURFACE, n, 1);
        let mut uv = Buffer::new(outputs, Outputs::UV, n, 2);
        let mut position = Buffer::new(outputs, Outputs::POSITION, n, 3);
        let mut normal = Buffer::new(outputs, Outputs::NORMAL, n, 3);
        let mut iterations = Buffer::new(outputs, Outputs::ITERATIONS, n, 1);
        let mut status = Buffer::new(outputs, Outputs::STATUS, n, 1);
        let mut residual = Buffer::new(outputs, Outputs::RESIDUAL, n, 1);
        let jobs = n.div_ceil(CHUNK);
        let summary = {
            let mut rt = t.runs(CHUNK, jobs);
            let mut rsurface = surface.runs(CHUNK, jobs);
            let mut ruv = uv.runs(2 * CHUNK, jobs);
            let mut rposition = position.runs(3 * CHUNK, jobs);
            let mut rnormal = normal.runs(3 * CHUNK, jobs);
            let mut riterations = iterations.runs(CHUNK, jobs);
            let mut rstatus = status.runs(CHUNK, jobs);
            let mut rresidual = residual.runs(CHUNK, jobs);
            // job j: hits [j CHUNK, (j + 1) CHUNK) and the runs of the same rays
            let work: Vec<Job> = hits
                .chunks(CHUNK)
                .map(|hits| Job {
                    hits,
                    t: rt.next().unwrap_or_default(),
                    surface: rsurface.next().unwrap_or_default(),
                    uv: ruv.next().unwrap_or_default(),
                    position: rposition.next().unwrap_or_default(),
                    normal: rnormal.next().unwrap_or_default(),
                    iterations: riterations.next().unwrap_or_default(),
                    status: rstatus.next().unwrap_or_default(),
                    residual: rresidual.next().unwrap_or_default(),
                })
                .collect();
            work.into_par_iter()
                .map(|job| job.run(scene))
                .reduce(|| HitSummary::EMPTY, |x, y| x.merge(&y))
        };
        // SAFETY: the runs of each buffer partition its `n k` elements (cut
        // every `CHUNK k`, job j's run holding the k values of each of its
        // `hits.len()` rays), and `Job::run` wrote every element of every
        // non-empty run; a panic in a job would have unwound past this
        // point, the buffers' lengths still 0.
        unsafe {
            HitArrays {
                t: t.assume_written(),
                surface: surface.assume_written(),
                uv: uv.assume_written(),
                position: position.assume_written(),
                normal: normal.assume_written(),
                iterations: iterations.assume_written(),
                status: status.assume_written(),
                residual: residual.assume_written(),
                summary,
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::surface::fixtures::quarter_cylinder;
    use std::sync::Arc;

    /// `n` hits, every third one a miss (of varying status), iterations
    /// beyond 255 on some, on the quarter cylinder's domain.
    fn hits(n: usize) -> Vec<Hit> {
        let st = [Status::NoSeed, Status::Diverged, Status::Unresolved];
        (0..n)
            .map(|i| {
                let it = (i * 37 % 300) as u32;
                if i % 3 == 2 {
                    Hit::miss(st[i % st.len()], it)
                } else {
                    let (u, v) = ((i % 101) as f64 / 100.0, (i % 53) as f64 / 52.0);
                    Hit {
                        t: 1.0 + i as f64,
                        surface: 0,
                        u,
                        v,
                        iterations: it,
                        status: Status::Converged,
                        residual: 1e-9 * i as f64,
                    }
                }
            })
            .collect()
    }

    /// The arrays element by element, the straightforward way (what the
    /// bindings built before the one-pass build).
    fn reference(scene: &Scene, hits: &[Hit]) -> HitArrays {
        let s = &scene.surfaces()[0];
        let nan = |k| vec![f64::NAN; k];
        let mut summary = HitSummary::EMPTY;
        hits.iter().for_each(|h| summary.add(h));
        let geo = |f: &dyn Fn(f64, f64) -> [f64; 3]| -> Vec<f64> {
            hits.iter()
                .flat_map(|h| {
                    if h.is_hit() {
                        f(h.u, h.v).to_vec()
                    } else {
                        nan(3)
                    }
                })
                .collect()
        };
        HitArrays {
            t: hits.iter().map(|h| h.t).collect(),
            surface: hits.iter().map(|h| h.surface).collect(),
            uv: hits
                .iter()
                .flat_map(|h| if h.is_hit() { vec![h.u, h.v] } else { nan(2) })
                .collect(),
            position: geo(&|u, v| s.point(u, v).to_array()),
            normal: geo(&|u, v| s.normal(u, v).to_array()),
            iterations: hits.iter().map(|h| h.iterations.min(255) as u8).collect(),
            status: hits.iter().map(|h| h.status as u8).collect(),
            residual: hits.iter().map(|h| h.residual).collect(),
            summary,
        }
    }

    fn bits(v: &[f64]) -> Vec<u64> {
        v.iter().map(|x| x.to_bits()).collect()
    }

    #[test]
    fn one_pass_build_matches_the_reference_bitwise_for_any_pool() {
        let scene = Scene::new(vec![Arc::new(quarter_cylinder())]);
        let all = Outputs((1 << Outputs::NAMES.len()) - 1);
        // 0 rays, less than a job, a job and a half (a short last run)
        for n in [0, 5, CHUNK + CHUNK / 2 + 1] {
            let h = hits(n);
            let want = reference(&scene, &h);
            for threads in [1, 3] {
                let pool = rayon::ThreadPoolBuilder::new()
                    .num_threads(threads)
                    .build()
                    .unwrap();
                let got = pool.install(|| HitArrays::build(&scene, &h, all));
                for (a, b) in [
                    (&got.t, &want.t),
                    (&got.uv, &want.uv),
                    (&got.position, &want.position),
                    (&got.normal, &want.normal),
                    (&got.residual, &want.residual),
                ] {
                    assert_eq!(bits(a), bits(b), "n {n}, threads {threads}");
                }
                assert_eq!(got.surface, want.surface);
                assert_eq!(got.iterations, want.iterations);
                assert_eq!(got.status, want.status);
                assert_eq!(got.summary, want.summary);
            }
        }
    }

    #[test]
    fn outputs_not_asked_for_are_empty_and_the_summary_is_always_there() {
        let scene = Scene::new(vec![Arc::new(quarter_cylinder())]);
        let h = hits(1000);
        let got = HitArrays::build(&scene, &h, Outputs(Outputs::T.0 | Outputs::NORMAL.0));
        assert_eq!((got.t.len(), got.normal.len()), (1000, 3000));
        assert!(got.surface.is_empty() && got.uv.is_empty() && got.position.is_empty());
        assert!(got.iterations.is_empty() && got.status.is_empty() && got.residual.is_empty());
        let none = HitArrays::build(&scene, &h, Outputs::default());
        assert!(none.t.is_empty() && none.normal.is_empty());
        assert_eq!(none.summary, reference(&scene, &h).summary);
        // every third ray a miss; iterations 0..299 saturate in the histogram
        assert_eq!(none.summary.hits(), 1000 - 1000 / 3);
        assert_eq!(none.summary.histogram.iter().sum::<u64>(), 1000);
        assert_eq!(none.summary.rays, 1000);
        assert_eq!(
            none.summary.histogram_trimmed().len(),
            256,
            "iterations >= 255 land in the last bin"
        );
    }
}
