//! Bindings for trim curves ([`crate::geometry::curve::Curve`]) and trimmed
//! regions ([`crate::geometry::trim::Trim`]).

use super::{to_py_err, PAR_THRESHOLD};
use crate::error::Error;
use crate::geometry::curve::Curve;
use crate::geometry::knots::MAX_ORDER;
use crate::geometry::trim::Trim;
use glam::DVec2;
use numpy::ndarray::{Array1, Array2, Array3};
use numpy::{IntoPyArray, PyArray1, PyArray2, PyArray3, PyReadonlyArray1, PyReadonlyArray2};
use pyo3::prelude::*;
use rayon::prelude::*;
use std::sync::Arc;

/// A validated 2D NURBS curve held by Rust. Built by `nurbsray.Curve`.
#[pyclass(name = "CurveData", module = "nurbsray._core", frozen)]
pub struct PyCurve {
    pub(crate) inner: Arc<Curve>,
}

#[pymethods]
impl PyCurve {
    #[new]
    #[pyo3(signature = (points, knots, degree, weights=None))]
    fn new(
        points: PyReadonlyArray2<'_, f64>,
        knots: PyReadonlyArray1<'_, f64>,
        degree: i64,
        weights: Option<PyReadonlyArray1<'_, f64>>,
    ) -> PyResult<Self> {
        let pa = points.as_array();
        if pa.shape()[1] != 2 {
            return Err(to_py_err(Error::invalid(
                "points",
                format!("expected shape (n, 2), got {:?}", pa.shape()),
            )));
        }
        let pts: Vec<DVec2> = pa.outer_iter().map(|p| DVec2::new(p[0], p[1])).collect();
        let degree = usize::try_from(degree).map_err(|_| {
            to_py_err(Error::invalid(
                "degree",
                format!("must be >= 1, got {degree}"),
            ))
        })?;
        let w = weights.map(|w| w.as_array().to_vec());
        let c = Curve::try_new(pts, knots.as_array().to_vec(), degree, w).map_err(to_py_err)?;
        Ok(Self { inner: Arc::new(c) })
    }

    /// Degree.
    #[getter]
    fn degree(&self) -> usize {
        self.inner.degree()
    }
    /// Control points (n, 2), a new array.
    #[getter]
    fn points<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        let p = self.inner.points();
        let flat: Vec<f64> = p.iter().flat_map(|x| x.to_array()).collect();
        Array2::from_shape_vec((p.len(), 2), flat)
            .expect("n points by construction")
            .into_pyarray(py)
    }
    /// Weights (n,) or None.
    #[getter]
    fn weights<'py>(&self, py: Python<'py>) -> Option<Bound<'py, PyArray1<f64>>> {
        self.inner
            .weights()
            .map(|w| Array1::from_vec(w.to_vec()).into_pyarray(py))
    }
    /// Knot vector.
    #[getter]
    fn knots<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        Array1::from_vec(self.inner.knots().knots().to_vec()).into_pyarray(py)
    }
    /// Parameter domain `(t0, t1)`.
    #[getter]
    fn domain(&self) -> (f64, f64) {
        self.inner.domain()
    }

    /// Points at the parameters `t` (k,): (k, 2). Parameters outside the
    /// domain are refused by the Python layer.
    fn evaluate<'py>(
        &self,
        py: Python<'py>,
        t: PyReadonlyArray1<'_, f64>,
    ) -> Bound<'py, PyArray2<f64>> {
        let t = t.as_array().to_vec();
        let c = self.inner.clone();
        let flat: Vec<f64> = py.detach(move || {
            let f = |x: &f64| c.point(*x).to_array();
            if t.len() < PAR_THRESHOLD {
                t.iter().flat_map(f).collect()
            } else {
                t.par_iter().flat_map_iter(f).collect()
            }
        });
        let k = flat.len() / 2;
        Array2::from_shape_vec((k, 2), flat)
            .expect("two coordinates per parameter")
            .into_pyarray(py)
    }

    /// The point and its derivatives up to `order` at each `t`: (k, order + 1, 2).
    fn derivatives<'py>(
        &self,
        py: Python<'py>,
        t: PyReadonlyArray1<'_, f64>,
        order: i64,
    ) -> PyResult<Bound<'py, PyArray3<f64>>> {
        if !(0..=MAX_ORDER as i64).contains(&order) {
            return Err(to_py_err(Error::invalid(
                "order",
                format!("must be in [0, {MAX_ORDER}], got {order}"),
            )));
        }
        let o = order as usize;
        let t = t.as_array().to_vec();
        let c = self.inner.clone();
        let flat: Vec<f64> = py.detach(move || {
            t.iter()
                .flat_map(|x| {
                    let d = c.derivs(*x, o);
                    (0..=o).flat_map(move |k| d[k].to_array())
                })
                .collect()
        });
        let k = flat.len() / (2 * (o + 1));
        Ok(Array3::from_shape_vec((k, o + 1, 2), flat)
            .expect("(order + 1) x 2 values per parameter")
            .into_pyarray(py))
    }
}

/// The kept region of one trimmed surface, held by Rust. Built by
/// `nurbsray.TrimmedSurface`.
#[pyclass(name = "TrimData", module = "nurbsray._core", frozen)]
pub struct PyTrim {
    pub(crate) inner: Arc<Trim>,
}

type Domain = ((f64, f64), (f64, f64));

#[pymethods]
impl PyTrim {
    #[new]
    fn new(
        py: Python<'_>,
        domain: Domain,
        loops: Vec<Vec<PyRef<'_, PyCurve>>>,
        tol: f64,
    ) -> PyResult<Self> {
        let lp: Vec<Vec<Curve>> = loops
            .iter()
            .map(|l| l.iter().map(|c| (*c.inner).clone()).collect())
            .collect();
        let t = py
            .detach(move || Trim::try_new(domain, &lp, tol))
            .map_err(to_py_err)?;
        Ok(Self { inner: Arc::new(t) })
    }

    /// Kept or not, per point (`u`, `v` of equal length).
    fn contains<'py>(
        &self,
        py: Python<'py>,
        u: PyReadonlyArray1<'_, f64>,
        v: PyReadonlyArray1<'_, f64>,
    ) -> PyResult<Bound<'py, PyArray1<bool>>> {
        let (u, v) = pair(&u, &v)?;
        let t = self.inner.clone();
        let out: Vec<bool> = py.detach(move || map_points(&u, &v, |a, b| t.contains(a, b)));
        Ok(Array1::from_vec(out).into_pyarray(py))
    }

    /// Winding number of the loops per point.
    fn winding<'py>(
        &self,
        py: Python<'py>,
        u: PyReadonlyArray1<'_, f64>,
        v: PyReadonlyArray1<'_, f64>,
    ) -> PyResult<Bound<'py, PyArray1<i32>>> {
        let (u, v) = pair(&u, &v)?;
        let t = self.inner.clone();
        let out: Vec<i32> = py.detach(move || map_points(&u, &v, |a, b| t.winding(a, b)));
        Ok(Array1::from_vec(out).into_pyarray(py))
    }

    /// Bounds `((u0, u1), (v0, v1))` of the kept region.
    fn bounds(&self) -> Domain {
        self.inner.bounds()
    }
    /// The ON tolerance in (u, v).
    #[getter]
    fn tol(&self) -> f64 {
        self.inner.tol()
    }
    /// Monotone Bézier segments of the loops.
    /// True if the kept region holds the whole domain (one loop along the
    /// domain's edge): the renderers then test no root of the surface.
    #[getter]
    fn keeps_domain(&self) -> bool {
        self.inner.keeps_domain()
    }
    #[getter]
    fn n_segments(&self) -> usize {
        self.inner.n_segments()
    }
}

fn pair(
    u: &PyReadonlyArray1<'_, f64>,
    v: &PyReadonlyArray1<'_, f64>,
) -> PyResult<(Vec<f64>, Vec<f64>)> {
    let (u, v) = (u.as_array().to_vec(), v.as_array().to_vec());
    if u.len() != v.len() {
        return Err(to_py_err(Error::invalid(
            "v",
            format!("has {} values but u has {}", v.len(), u.len()),
        )));
    }
    Ok((u, v))
}

fn map_points<T: Send>(u: &[f64], v: &[f64], f: impl Fn(f64, f64) -> T + Sync) -> Vec<T> {
    if u.len() < PAR_THRESHOLD {
        u.iter().zip(v).map(|(&a, &b)| f(a, b)).collect()
    } else {
        u.par_iter().zip(v).map(|(&a, &b)| f(a, b)).collect()
    }
}

pub(crate) fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyCurve>()?;
    m.add_class::<PyTrim>()?;
    Ok(())
}
