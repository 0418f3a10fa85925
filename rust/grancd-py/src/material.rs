//! `grancd._core.NeoHookean`: vectorised evaluation of the plane-strain neo-Hookean law.

use crate::errors::{config_error, run_detached, to_py_err};
use grancd_core::material;
use nalgebra::Matrix2;
use numpy::{PyArray1, PyArray3, PyArrayMethods, PyReadonlyArray3, PyUntypedArrayMethods};
use pyo3::prelude::*;

type Arr1<'py> = Bound<'py, PyArray1<f64>>;
type Arr3<'py> = Bound<'py, PyArray3<f64>>;

#[pyclass(module = "grancd._core", frozen)]
pub struct NeoHookean {
    inner: material::NeoHookean,
}

/// Deformation gradients (n, 2, 2) as a flat row-major slice, copied only if not contiguous.
fn gradients(py: Python<'_>, f: &PyReadonlyArray3<'_, f64>) -> PyResult<Vec<Matrix2<f64>>> {
    let shape = f.shape();
    if shape[1] != 2 || shape[2] != 2 {
        return Err(config_error(
            py,
            format!("F must have shape (n, 2, 2), got {shape:?}"),
        ));
    }
    let view = f.as_array();
    let mut out = Vec::with_capacity(shape[0]);
    for (n, m) in view.outer_iter().enumerate() {
        let g = Matrix2::new(m[[0, 0]], m[[0, 1]], m[[1, 0]], m[[1, 1]]);
        if !g.iter().all(|x| x.is_finite()) {
            return Err(config_error(
                py,
                format!(
                    "F[{n}] has non-finite entries: {:?} (allowed: finite values)",
                    g.as_slice()
                ),
            ));
        }
        out.push(g);
    }
    Ok(out)
}

fn push_matrix(out: &mut Vec<f64>, m: &Matrix2<f64>) {
    out.extend_from_slice(&[m[(0, 0)], m[(0, 1)], m[(1, 0)], m[(1, 1)]]);
}

/// Attach the index of the offending gradient to an inverted-element error.
fn with_index(e: grancd_core::GrancdError, n: usize) -> grancd_core::GrancdError {
    match e {
        grancd_core::GrancdError::ElementInverted { jacobian, .. } => {
            grancd_core::GrancdError::InvalidInput(format!(
                "F[{n}] has J = det F = {jacobian:.6e} (allowed: J > 0)"
            ))
        }
        other => other,
    }
}

impl NeoHookean {
    /// Evaluate `per` on every gradient of `f` (n, 2, 2) with the interpreter released; `per`
    /// appends `width` values. An inverted gradient is reported with its index.
    fn evaluate<F>(
        &self,
        py: Python<'_>,
        f: &PyReadonlyArray3<'_, f64>,
        width: usize,
        per: F,
    ) -> PyResult<(Vec<f64>, usize)>
    where
        F: Fn(&material::NeoHookean, &Matrix2<f64>, &mut Vec<f64>) -> grancd_core::Result<()>
            + Send,
    {
        let fs = gradients(py, f)?;
        let n = fs.len();
        let m = self.inner;
        let flat = run_detached(py, move || {
            let mut out = Vec::with_capacity(width * fs.len());
            for (i, g) in fs.iter().enumerate() {
                per(&m, g, &mut out).map_err(|e| with_index(e, i))?;
            }
            Ok(out)
        })?;
        Ok((flat, n))
    }
}

#[pymethods]
impl NeoHookean {
    #[new]
    #[pyo3(signature = (e, nu))]
    fn new(py: Python<'_>, e: f64, nu: f64) -> PyResult<Self> {
        material::NeoHookean::new(e, nu)
            .map(|inner| NeoHookean { inner })
            .map_err(|err| to_py_err(py, err))
    }

    #[getter(E)]
    fn youngs_modulus(&self) -> f64 {
        self.inner.youngs_modulus()
    }
    #[getter]
    fn nu(&self) -> f64 {
        self.inner.poisson_ratio()
    }
    #[getter]
    fn mu(&self) -> f64 {
        self.inner.shear_modulus()
    }
    #[getter]
    fn lam(&self) -> f64 {
        self.inner.lame_lambda()
    }
    #[getter]
    fn e_star(&self) -> f64 {
        self.inner.plane_strain_modulus()
    }

    /// Strain energy density for each F of shape (n, 2, 2) -> (n,).
    fn energy<'py>(
        &self,
        py: Python<'py>,
        f: PyReadonlyArray3<'py, f64>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let (flat, _) = self.evaluate(py, &f, 1, |m, g, out| {
            out.push(m.energy(g)?);
            Ok(())
        })?;
        Ok(PyArray1::from_vec(py, flat))
    }

    /// First Piola–Kirchhoff stress (n, 2, 2).
    fn piola<'py>(
        &self,
        py: Python<'py>,
        f: PyReadonlyArray3<'py, f64>,
    ) -> PyResult<Bound<'py, PyArray3<f64>>> {
        let (flat, n) = self.evaluate(py, &f, 4, |m, g, out| {
            push_matrix(out, &m.piola(g)?);
            Ok(())
        })?;
        PyArray1::from_vec(py, flat).reshape([n, 2, 2])
    }

    /// Consistent tangent dP/dF as (n, 4, 4) over the ordering (11, 12, 21, 22).
    fn tangent<'py>(
        &self,
        py: Python<'py>,
        f: PyReadonlyArray3<'py, f64>,
    ) -> PyResult<Bound<'py, PyArray3<f64>>> {
        let (flat, n) = self.evaluate(py, &f, 16, |m, g, out| {
            let a = m.tangent(g)?;
            // row-major: entry (voigt(i,J), voigt(k,L))
            out.extend((0..16).map(|k| a[(k / 4, k % 4)]));
            Ok(())
        })?;
        PyArray1::from_vec(py, flat).reshape([n, 4, 4])
    }

    /// Cauchy stress: in-plane block (n, 2, 2) and out-of-plane component (n,).
    fn cauchy<'py>(
        &self,
        py: Python<'py>,
        f: PyReadonlyArray3<'py, f64>,
    ) -> PyResult<(Arr3<'py>, Arr1<'py>)> {
        // five values per gradient: the in-plane block (row-major) then σ33
        let (flat, n) = self.evaluate(py, &f, 5, |m, g, out| {
            let s = m.cauchy(g)?;
            push_matrix(out, &s.in_plane);
            out.push(s.zz);
            Ok(())
        })?;
        let in_plane: Vec<f64> = flat
            .chunks(5)
            .flat_map(|c| c[..4].iter().copied())
            .collect();
        let zz: Vec<f64> = flat.chunks(5).map(|c| c[4]).collect();
        Ok((
            PyArray1::from_vec(py, in_plane).reshape([n, 2, 2])?,
            PyArray1::from_vec(py, zz),
        ))
    }

    fn __repr__(&self) -> String {
        format!(
            "NeoHookean(E={}, nu={})",
            self.inner.youngs_modulus(),
            self.inner.poisson_ratio()
        )
    }
}
