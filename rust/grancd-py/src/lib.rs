//! Thin pyo3 layer over `grancd-core`: array conversions, native handles, error mapping. No physics
//! lives here; every computation is a call into the core with the interpreter released.

mod errors;
mod material;
mod system;

use grancd_core::integrator::ContactStatus;
use pyo3::prelude::*;
use pyo3::types::PyDict;

/// Size the native thread pool (0 = one thread per core). The pool can be sized once per process,
/// before the first parallel computation; returns the number of threads actually in use, which
/// differs from the request if the pool already existed.
#[pyfunction]
fn init_threads(n: usize) -> usize {
    // An error only means the global pool already exists; its size is what is reported.
    let _ = rayon::ThreadPoolBuilder::new()
        .num_threads(n)
        .build_global();
    rayon::current_num_threads()
}

/// The vector instructions the native kernels use: "baseline", "avx2" or "avx512" (the widest the
/// CPU has, unless lowered by [`set_vector_width`]).
#[pyfunction]
fn vector_width() -> &'static str {
    grancd_core::simd::vector_width().name()
}

/// Use at most `limit` ("baseline", "avx2", "avx512") from now on; returns the width in use. The
/// results are bit-identical for every width; this exists to measure what the width buys.
#[pyfunction]
fn set_vector_width(py: Python<'_>, limit: &str) -> PyResult<&'static str> {
    errors::guarded(py, || {
        let limit = grancd_core::simd::VectorWidth::from_name(limit)?;
        Ok(grancd_core::simd::set_vector_width(limit).name())
    })
}

/// Panic with `message` inside the guard every binding calls the core through: a test that a
/// panic (a bug; the core does not panic on input) reaches Python as `grancd.SolverError`.
#[pyfunction]
fn _panic_inside_guard(py: Python<'_>, message: String) -> PyResult<()> {
    errors::guarded(py, || -> grancd_core::Result<()> { panic!("{message}") })
}

#[pymodule]
fn _core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    m.add_class::<material::NeoHookean>()?;
    m.add_class::<system::ContactSystem>()?;
    m.add_function(wrap_pyfunction!(init_threads, m)?)?;
    m.add_function(wrap_pyfunction!(vector_width, m)?)?;
    m.add_function(wrap_pyfunction!(set_vector_width, m)?)?;
    m.add_function(wrap_pyfunction!(_panic_inside_guard, m)?)?;
    m.add_function(wrap_pyfunction!(system::solver_param_schema, m)?)?;
    m.add_function(wrap_pyfunction!(system::check_solver_params, m)?)?;
    m.add_function(wrap_pyfunction!(system::contact_param_schema, m)?)?;
    m.add_function(wrap_pyfunction!(system::check_contact_params, m)?)?;
    let status = PyDict::new(m.py());
    for s in ContactStatus::ALL {
        status.set_item(s.name(), s.code())?;
    }
    m.add("CONTACT_STATUS", status)?;
    Ok(())
}
