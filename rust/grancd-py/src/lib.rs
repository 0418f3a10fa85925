//! Thin pyo3 layer over `grancd-core`: array conversions, native handles, error mapping. No physics
//! lives here; every computation is a call into the core with the interpreter released.

mod errors;
mod material;
mod simulation;

use pyo3::prelude::*;

#[pymodule]
fn _core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    m.add_class::<material::NeoHookean>()?;
    m.add_class::<simulation::Simulation>()?;
    m.add_function(wrap_pyfunction!(simulation::solver_param_names, m)?)?;
    m.add_function(wrap_pyfunction!(simulation::solver_param_defaults, m)?)?;
    Ok(())
}
