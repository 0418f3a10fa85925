//! `grancd._core.ContactSystem`: the native contact-dynamics handle. Converts arrays and parameter
//! dictionaries; every step runs in the core with the interpreter released.

use std::collections::HashMap;

use grancd_core::contact::{check_friction, Wall};
use grancd_core::fem::{bodies_from_templates, Body, ElementKind, MassKind, MeshTemplate};
use grancd_core::integrator::{
    self, find_spec, params_from_values, unknown_key, Checkpoint, ContactParams, EnergyBalance,
    ParamKind, ParamSection, ParamSpec, ParamValue, RejectionCause, SolverParams, StepReport,
    SystemState, WALL_COLUMNS, WARM_KEY_COLUMNS,
};
use grancd_core::material::NeoHookean;
use grancd_core::GrancdError;
use numpy::PyUntypedArrayMethods;
use numpy::{PyArray1, PyArray2, PyArrayMethods, PyReadonlyArray1, PyReadonlyArray2};
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyDict, PyTuple};

use crate::errors::{config_error, guarded, run_detached, to_py_err};

fn bad(name: &str, value: impl std::fmt::Display, allowed: &str) -> GrancdError {
    GrancdError::invalid_parameter(name, value, allowed)
}

/// The Python value of a knob as the schema's kind says, or an error naming the key.
fn param_value<P: ParamSection>(
    spec: &ParamSpec<P>,
    v: &Bound<'_, PyAny>,
) -> Result<ParamValue, GrancdError> {
    let wrong = || bad(&spec.key(), v.to_string(), &spec.allowed());
    Ok(match spec.kind {
        // bool is an int in Python: not a number here
        ParamKind::Float if !v.is_instance_of::<PyBool>() => {
            ParamValue::Float(v.extract::<f64>().map_err(|_| wrong())?)
        }
        ParamKind::Count if !v.is_instance_of::<PyBool>() => {
            ParamValue::Count(v.extract::<u64>().map_err(|_| wrong())?)
        }
        ParamKind::Flag => ParamValue::Flag(v.extract::<bool>().map_err(|_| wrong())?),
        ParamKind::Vector2 => ParamValue::Vector2(v.extract::<[f64; 2]>().map_err(|_| wrong())?),
        ParamKind::Choice(names) => {
            let text = v.extract::<String>().map_err(|_| wrong())?;
            let name = names.iter().find(|&&n| n == text).ok_or_else(wrong)?;
            ParamValue::Choice(name)
        }
        _ => return Err(wrong()),
    })
}

fn value_object<'py>(py: Python<'py>, v: ParamValue) -> PyResult<Bound<'py, PyAny>> {
    Ok(match v {
        ParamValue::Float(x) => x.into_pyobject(py)?.into_any(),
        ParamValue::Count(n) => n.into_pyobject(py)?.into_any(),
        ParamValue::Flag(b) => b.into_pyobject(py)?.to_owned().into_any(),
        ParamValue::Choice(s) => s.into_pyobject(py)?.into_any(),
        ParamValue::Vector2(g) => PyTuple::new(py, g)?.into_any(),
    })
}

/// Build a core parameter struct from a `{name: value}` dictionary by its schema
/// (`SOLVER_PARAMS` or `CONTACT_PARAMS` of the core); unknown names, values of the wrong kind and out of
/// range are errors naming the key (`params_from_values`).
fn params_from_dict<P: ParamSection>(d: &Bound<'_, PyDict>) -> Result<P, GrancdError> {
    let mut values = Vec::with_capacity(d.len());
    for (k, v) in d.iter() {
        let name: String = k.extract().map_err(|_| {
            GrancdError::InvalidInput(format!("parameter name {k} is not a string"))
        })?;
        let spec = find_spec::<P>(&name).ok_or_else(|| unknown_key::<P>(&name))?;
        values.push((name, param_value(spec, &v)?));
    }
    params_from_values(values)
}

/// The energy budget as a dict (J per metre of thickness), with its residual.
fn energy_dict<'py>(py: Python<'py>, e: &EnergyBalance) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("wall_work", e.wall_work)?;
    d.set_item("external_work", e.external_work)?;
    d.set_item("kinetic_change", e.kinetic_change)?;
    d.set_item("elastic_change", e.elastic_change)?;
    d.set_item("friction_dissipation", e.friction_dissipation)?;
    d.set_item("normal_dissipation", e.normal_dissipation)?;
    d.set_item("impact_dissipation", e.impact_dissipation)?;
    d.set_item("numerical_dissipation", e.numerical_dissipation)?;
    d.set_item("residual", e.residual())?;
    Ok(d)
}

fn report_dict<'py>(py: Python<'py>, r: &StepReport) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("step", r.step)?;
    d.set_item("time", r.time)?;
    d.set_item("dt", r.dt)?;
    d.set_item("rejections", r.rejections)?;
    d.set_item("last_rejection", r.last_rejection.clone())?;
    d.set_item("newton_iterations", r.newton_iterations)?;
    d.set_item("newton_velocity_change", r.newton_velocity_change)?;
    let trace: Vec<(f64, f64, u32, u32)> = r
        .newton_trace
        .iter()
        .map(|it| {
            (
                it.velocity_change,
                it.residual,
                it.nlgs_sweeps,
                it.refactorisations,
            )
        })
        .collect();
    d.set_item("newton_trace", trace)?;
    d.set_item("newton_residual", r.newton_residual)?;
    d.set_item("halvings", r.halvings)?;
    d.set_item("refactorisations", r.refactorisations)?;
    d.set_item("compliance_updates", r.compliance_updates)?;
    d.set_item("shifted_factorisations", r.shifted_factorisations)?;
    d.set_item("nlgs_sweeps", r.nlgs_sweeps)?;
    d.set_item("nlgs_solves", r.nlgs_solves)?;
    d.set_item("law_residual", r.law_residual)?;
    d.set_item("contacts", r.contacts)?;
    d.set_item("active_contacts", r.active_contacts)?;
    d.set_item("max_penetration", r.max_penetration)?;
    d.set_item("new_penetration", r.new_penetration)?;
    d.set_item("unguarded", r.unguarded)?;
    d.set_item("relinearisations", r.relinearisations)?;
    d.set_item("reversed_starts", r.reversed_starts)?;
    d.set_item("rescued", r.rescued)?;
    d.set_item("energy", energy_dict(py, &r.energy)?)?;
    d.set_item("time_detection", r.time_detection)?;
    d.set_item("time_bulk", r.time_bulk)?;
    d.set_item("time_factorisation", r.time_factorisation)?;
    d.set_item("time_free_velocity", r.time_free_velocity)?;
    d.set_item("time_nlgs", r.time_nlgs)?;
    d.set_item("time_nlgs_sweeps", r.time_nlgs_sweeps)?;
    d.set_item("time_update", r.time_update)?;
    d.set_item("time_total", r.time_total)?;
    Ok(d)
}

fn node_array<'py>(py: Python<'py>, flat: &[f64]) -> PyResult<Bound<'py, PyArray2<f64>>> {
    PyArray1::from_slice(py, flat).reshape([flat.len() / 2, 2])
}

type Arr1<'py> = Bound<'py, PyArray1<f64>>;
type Arr2<'py> = Bound<'py, PyArray2<f64>>;
/// A wall as given by Python: point, inward normal, velocity, friction.
type WallSpec = ([f64; 2], [f64; 2], [f64; 2], f64);

#[pyclass(module = "grancd._core")]
pub struct ContactSystem {
    inner: integrator::ContactSystem,
}

impl ContactSystem {
    fn body(&self, py: Python<'_>, p: usize) -> PyResult<&Body> {
        self.inner.body(p).ok_or_else(|| {
            config_error(
                py,
                format!(
                    "particle index {p} out of range (allowed: 0 <= p < {})",
                    self.inner.n_particles()
                ),
            )
        })
    }
}

#[pymethods]
impl ContactSystem {
    /// `templates`: list of `(triangles (m, 3), boundary (n_b,))` connectivities;
    /// `particles`: list of `(template index, reference nodes (n, 2))`; `walls`: list of
    /// `(point, inward normal, velocity, friction)`; `params`: dict of `SolverParams` fields.
    #[new]
    #[allow(clippy::too_many_arguments)]
    #[pyo3(signature = (templates, particles, e, nu, rho, walls, friction, params, element="t3", mass="lumped"))]
    fn new(
        py: Python<'_>,
        templates: Vec<(PyReadonlyArray2<'_, i64>, PyReadonlyArray1<'_, i64>)>,
        particles: Vec<(usize, PyReadonlyArray2<'_, f64>)>,
        e: f64,
        nu: f64,
        rho: f64,
        walls: Vec<WallSpec>,
        friction: f64,
        params: &Bound<'_, PyDict>,
        element: &str,
        mass: &str,
    ) -> PyResult<Self> {
        let err = |e: GrancdError| to_py_err(py, e);
        let params = params_from_dict::<SolverParams>(params).map_err(err)?;
        check_friction("contact.friction", friction).map_err(err)?;
        let material = NeoHookean::new(e, nu).map_err(err)?;
        let element = ElementKind::from_name(element).map_err(err)?;
        let mass = MassKind::from_name(mass).map_err(err)?;
        let mut meshes = Vec::with_capacity(templates.len());
        for (i, (tri, bnd)) in templates.iter().enumerate() {
            let shape = tri.shape();
            if shape[1] != 3 {
                return Err(config_error(
                    py,
                    format!("template {i}: triangles must have shape (m, 3)"),
                ));
            }
            let mut triangles = Vec::with_capacity(shape[0]);
            for row in tri.as_array().outer_iter() {
                let t = [row[0], row[1], row[2]];
                if t.iter().any(|&x| x < 0) {
                    return Err(config_error(
                        py,
                        format!("template {i}: negative node index"),
                    ));
                }
                triangles.push([t[0] as usize, t[1] as usize, t[2] as usize]);
            }
            let boundary: Vec<usize> = bnd
                .as_array()
                .iter()
                .map(|&x| usize::try_from(x).unwrap_or(usize::MAX))
                .collect();
            meshes.push(MeshTemplate {
                triangles,
                boundary,
            });
        }
        let mut placed = Vec::with_capacity(particles.len());
        for (p, (template, nodes)) in particles.iter().enumerate() {
            if nodes.shape()[1] != 2 {
                return Err(config_error(
                    py,
                    format!("particle {p}: nodes must have shape (n, 2)"),
                ));
            }
            let xy: Vec<[f64; 2]> = nodes
                .as_array()
                .outer_iter()
                .map(|r| [r[0], r[1]])
                .collect();
            placed.push((*template, xy));
        }
        let bodies = guarded(py, || {
            bodies_from_templates(&meshes, placed, material, rho, element, mass)
        })?;
        let walls = guarded(py, || {
            walls
                .into_iter()
                .map(|(point, normal, velocity, mu)| {
                    Wall::new(point, normal, velocity)?.with_friction(mu)
                })
                .collect::<Result<Vec<_>, _>>()
        })?;
        let inner = run_detached(py, move || {
            integrator::ContactSystem::new(bodies, walls, friction, params)
        })?;
        Ok(ContactSystem { inner })
    }

    /// Advance `n` accepted steps (the interpreter is released meanwhile).
    fn advance(&mut self, py: Python<'_>, n: u64) -> PyResult<()> {
        let inner = &mut self.inner;
        run_detached(py, move || inner.advance(n))
    }

    /// Advance until `time` (the last step lands on it) or `max_steps`; returns steps taken.
    #[pyo3(signature = (time, max_steps=u64::MAX))]
    fn advance_to(&mut self, py: Python<'_>, time: f64, max_steps: u64) -> PyResult<u64> {
        let inner = &mut self.inner;
        run_detached(py, move || inner.advance_to(time, max_steps))
    }

    #[getter]
    fn time(&self) -> f64 {
        self.inner.time()
    }
    #[getter]
    fn step(&self) -> u64 {
        self.inner.step_count()
    }
    #[getter]
    fn dt(&self) -> f64 {
        self.inner.current_dt()
    }
    #[getter]
    fn alert_distance(&self) -> f64 {
        self.inner.alert_distance()
    }
    #[getter]
    fn n_particles(&self) -> usize {
        self.inner.n_particles()
    }

    /// Current nodal positions of particle `p`, (n, 2).
    fn positions<'py>(&self, py: Python<'py>, p: usize) -> PyResult<Bound<'py, PyArray2<f64>>> {
        node_array(py, self.body(py, p)?.q())
    }

    /// Current nodal velocities of particle `p`, (n, 2).
    fn velocities<'py>(&self, py: Python<'py>, p: usize) -> PyResult<Bound<'py, PyArray2<f64>>> {
        node_array(py, self.body(py, p)?.v())
    }

    /// Replace the positions and velocities of particle `p`.
    fn set_state(
        &mut self,
        py: Python<'_>,
        p: usize,
        q: PyReadonlyArray2<'_, f64>,
        v: PyReadonlyArray2<'_, f64>,
    ) -> PyResult<()> {
        let q: Vec<f64> = q.as_array().iter().copied().collect();
        let v: Vec<f64> = v.as_array().iter().copied().collect();
        guarded(py, || self.inner.set_particle_state(p, &q, &v))
    }

    /// Restore the clock and the wall positions (resume from a checkpoint).
    fn set_clock(&mut self, py: Python<'_>, time: f64, step: u64, dt: f64) -> PyResult<()> {
        guarded(py, || self.inner.set_clock(time, step, dt))
    }

    fn set_wall(
        &mut self,
        py: Python<'_>,
        w: usize,
        point: [f64; 2],
        velocity: [f64; 2],
    ) -> PyResult<()> {
        guarded(py, || self.inner.set_wall(w, point, velocity))
    }

    /// Walls as (n_walls, 3, 2): point, inward normal, velocity.
    fn walls<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let flat: Vec<f64> = self
            .inner
            .walls()
            .iter()
            .flat_map(|w| [w.point, w.normal, w.velocity].into_iter().flatten())
            .collect();
        Ok(PyArray1::from_vec(py, flat))
    }

    /// Per-element Cauchy stress of particle `p`: in-plane (m, 2, 2) flattened to (m, 4), σ33 (m,),
    /// J (m,), reference areas (m,).
    fn element_fields<'py>(
        &self,
        py: Python<'py>,
        p: usize,
    ) -> PyResult<(Arr2<'py>, Arr1<'py>, Arr1<'py>, Arr1<'py>)> {
        let body = self.body(py, p)?;
        let q = body.q().to_vec();
        let (stress, js) = guarded(py, || {
            let stress = body.element_cauchy(&q).map_err(|e| e.in_particle(p))?;
            Ok((stress, body.element_jacobians(&q)?))
        })?;
        let areas: Vec<f64> = body.reference_elements().iter().map(|t| t.area).collect();
        let flat: Vec<f64> = stress
            .iter()
            .flat_map(|s| {
                let m = s.in_plane;
                [m[(0, 0)], m[(0, 1)], m[(1, 0)], m[(1, 1)]]
            })
            .collect();
        let zz: Vec<f64> = stress.iter().map(|s| s.zz).collect();
        Ok((
            PyArray1::from_vec(py, flat).reshape([stress.len(), 4])?,
            PyArray1::from_vec(py, zz),
            PyArray1::from_vec(py, js),
            PyArray1::from_vec(py, areas),
        ))
    }

    /// Deformed area of every particle (Σ J A0).
    fn particle_areas<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let areas = guarded(py, || {
            self.inner
                .bodies()
                .enumerate()
                .map(|(p, b)| b.deformed_area(b.q()).map_err(|e| e.in_particle(p)))
                .collect::<Result<Vec<f64>, _>>()
        })?;
        Ok(PyArray1::from_vec(py, areas))
    }

    /// (kinetic, elastic) energy per unit thickness (J/m).
    fn energies(&self, py: Python<'_>) -> PyResult<(f64, f64)> {
        guarded(py, || self.inner.energies())
    }

    /// Contacts of the last step as a dict of arrays (the columns of the core's `ContactTable`).
    fn contacts<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let t = guarded(py, || Ok(self.inner.contact_table()))?;
        let n = t.len();
        let d = PyDict::new(py);
        d.set_item("candidate", PyArray1::from_vec(py, t.candidate))?;
        d.set_item("node", PyArray1::from_vec(py, t.node))?;
        d.set_item("antagonist", PyArray1::from_vec(py, t.antagonist))?;
        d.set_item("wall", PyArray1::from_vec(py, t.wall))?;
        d.set_item(
            "segment",
            PyArray1::from_vec(py, t.segment).reshape([n, 2])?,
        )?;
        d.set_item("xi", PyArray1::from_vec(py, t.xi))?;
        d.set_item("normal", PyArray1::from_vec(py, t.normal).reshape([n, 2])?)?;
        d.set_item("gap", PyArray1::from_vec(py, t.gap))?;
        d.set_item("impulse_t", PyArray1::from_vec(py, t.impulse_t))?;
        d.set_item("impulse_n", PyArray1::from_vec(py, t.impulse_n))?;
        d.set_item("status", PyArray1::from_vec(py, t.status))?;
        Ok(d)
    }

    /// Force of the particles on each wall over the last step: (n_walls, 2) vectors, and the
    /// summed normal forces (n_walls,), N per metre of thickness.
    fn wall_forces<'py>(&self, py: Python<'py>) -> PyResult<(Arr2<'py>, Arr1<'py>)> {
        let nw = self.inner.walls().len();
        let rep = self.inner.last_report();
        let mut f = vec![0.0; 2 * nw];
        let mut normal = vec![0.0; nw];
        for (w, wf) in rep.wall_forces.iter().enumerate().take(nw) {
            f[2 * w] = wf.force[0];
            f[2 * w + 1] = wf.force[1];
            normal[w] = wf.normal_force;
        }
        Ok((
            PyArray1::from_vec(py, f).reshape([nw, 2])?,
            PyArray1::from_vec(py, normal),
        ))
    }

    /// The complete state (checkpoint) as a flat dict of arrays, ready for `numpy.savez`; the
    /// arrays and their format version are the core's [`Checkpoint`].
    fn get_state<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let f = guarded(py, || Ok(self.inner.state().to_flat()))?;
        let d = PyDict::new(py);
        d.set_item("format", PyArray1::from_vec(py, f.format))?;
        d.set_item("positions", PyArray1::from_vec(py, f.positions))?;
        d.set_item("velocities", PyArray1::from_vec(py, f.velocities))?;
        d.set_item("dof_offsets", PyArray1::from_vec(py, f.dof_offsets))?;
        d.set_item(
            "refresh_positions",
            PyArray1::from_vec(py, f.refresh_positions),
        )?;
        d.set_item("refresh_offsets", PyArray1::from_vec(py, f.refresh_offsets))?;
        d.set_item("refresh_h", PyArray1::from_vec(py, f.refresh_h))?;
        d.set_item("refresh_theta", PyArray1::from_vec(py, f.refresh_theta))?;
        d.set_item("refresh_step", PyArray1::from_vec(py, f.refresh_step))?;
        d.set_item("refresh_valid", PyArray1::from_vec(py, f.refresh_valid))?;
        d.set_item("increments", PyArray1::from_vec(py, f.increments))?;
        d.set_item(
            "increment_offsets",
            PyArray1::from_vec(py, f.increment_offsets),
        )?;
        let m = f.warm_keys.len() / WARM_KEY_COLUMNS;
        d.set_item(
            "warm_keys",
            PyArray1::from_vec(py, f.warm_keys).reshape([m, WARM_KEY_COLUMNS])?,
        )?;
        d.set_item(
            "warm_impulses",
            PyArray1::from_vec(py, f.warm_impulses).reshape([m, 2])?,
        )?;
        let nw = f.walls.len() / WALL_COLUMNS;
        d.set_item(
            "walls",
            PyArray1::from_vec(py, f.walls).reshape([nw, WALL_COLUMNS])?,
        )?;
        d.set_item("clock", PyArray1::from_vec(py, f.clock))?;
        d.set_item("counters", PyArray1::from_vec(py, f.counters))?;
        Ok(d)
    }

    /// Continue from a dict produced by `get_state` (for the same particles, walls, params); a
    /// checkpoint of another format, or a corrupt one, is a `ConfigError` that says which.
    fn set_state_all(&mut self, py: Python<'_>, state: &Bound<'_, PyDict>) -> PyResult<()> {
        fn get<'py, T: numpy::Element + Copy>(
            py: Python<'py>,
            d: &Bound<'py, PyDict>,
            key: &str,
        ) -> PyResult<Vec<T>> {
            match get_optional(py, d, key)? {
                Some(values) => Ok(values),
                None => Err(config_error(py, format!("checkpoint lacks `{key}`"))),
            }
        }
        /// The field's values, or `None` when the checkpoint has no such field.
        fn get_optional<'py, T: numpy::Element + Copy>(
            py: Python<'py>,
            d: &Bound<'py, PyDict>,
            key: &str,
        ) -> PyResult<Option<Vec<T>>> {
            let Some(item) = d.get_item(key)? else {
                return Ok(None);
            };
            let arr = item.cast_into::<numpy::PyArrayDyn<T>>().map_err(|_| {
                config_error(py, format!("checkpoint field `{key}` has the wrong type"))
            })?;
            let ro = arr.readonly();
            Ok(Some(ro.as_array().iter().copied().collect()))
        }
        // A checkpoint from before format versions has no `format`, and format 1 has no velocity
        // increments: they are read as empty, and the core says which format lacks what.
        let format = get_optional(py, state, "format")?.unwrap_or_default();
        let increments = get_optional(py, state, "increments")?.unwrap_or_default();
        let increment_offsets = get_optional(py, state, "increment_offsets")?.unwrap_or_default();
        let flat = Checkpoint {
            format,
            positions: get(py, state, "positions")?,
            velocities: get(py, state, "velocities")?,
            dof_offsets: get(py, state, "dof_offsets")?,
            refresh_positions: get(py, state, "refresh_positions")?,
            refresh_offsets: get(py, state, "refresh_offsets")?,
            refresh_h: get(py, state, "refresh_h")?,
            refresh_theta: get(py, state, "refresh_theta")?,
            refresh_step: get(py, state, "refresh_step")?,
            refresh_valid: get(py, state, "refresh_valid")?,
            increments,
            increment_offsets,
            warm_keys: get(py, state, "warm_keys")?,
            warm_impulses: get(py, state, "warm_impulses")?,
            walls: get(py, state, "walls")?,
            clock: get(py, state, "clock")?,
            counters: get(py, state, "counters")?,
        };
        let inner = &mut self.inner;
        run_detached(py, move || inner.restore(&SystemState::from_flat(&flat)?))
    }

    /// Counters of the last accepted step.
    fn last_report<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        report_dict(py, self.inner.last_report())
    }

    /// Counters of the steps since the last call (sums, maxima, wall impulses), and start a new
    /// interval.
    fn take_interval<'py>(&mut self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let t = self.inner.take_interval();
        let d = PyDict::new(py);
        d.set_item("steps", t.steps)?;
        d.set_item("duration", t.duration)?;
        d.set_item("rejections", t.rejections)?;
        d.set_item("newton_iterations", t.newton_iterations)?;
        d.set_item("nlgs_sweeps", t.nlgs_sweeps)?;
        d.set_item("refactorisations", t.refactorisations)?;
        d.set_item("max_penetration", t.max_penetration)?;
        d.set_item("new_penetration", t.new_penetration)?;
        d.set_item("unguarded", t.unguarded)?;
        d.set_item("rescued", t.rescued)?;
        d.set_item("energy", energy_dict(py, &t.energy)?)?;
        let nw = self.inner.walls().len();
        let mut impulse = vec![0.0; 2 * nw];
        let mut normal = vec![0.0; nw];
        for (w, (i, n)) in t
            .wall_impulse
            .iter()
            .zip(&t.wall_normal_impulse)
            .enumerate()
        {
            impulse[2 * w] = i[0];
            impulse[2 * w + 1] = i[1];
            normal[w] = *n;
        }
        d.set_item(
            "wall_impulse",
            PyArray1::from_vec(py, impulse).reshape([nw, 2])?,
        )?;
        d.set_item("wall_normal_impulse", PyArray1::from_vec(py, normal))?;
        Ok(d)
    }

    /// Totals over the run.
    fn totals<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let t = self.inner.totals();
        let d = PyDict::new(py);
        let items: HashMap<&str, f64> = HashMap::from([
            ("steps", t.steps as f64),
            ("rejections", t.rejections as f64),
            ("newton_iterations", t.newton_iterations as f64),
            ("refactorisations", t.refactorisations as f64),
            ("compliance_updates", t.compliance_updates as f64),
            ("shifted_factorisations", t.shifted_factorisations as f64),
            ("nlgs_sweeps", t.nlgs_sweeps as f64),
            ("nlgs_solves", t.nlgs_solves as f64),
            ("max_penetration", t.max_penetration),
            ("new_penetration", t.new_penetration),
            ("unguarded", t.unguarded as f64),
            ("relinearisations", t.relinearisations as f64),
            ("reversed_starts", t.reversed_starts as f64),
            ("rescued", t.rescued as f64),
            ("time_detection", t.time_detection),
            ("time_bulk", t.time_bulk),
            ("time_factorisation", t.time_factorisation),
            ("time_free_velocity", t.time_free_velocity),
            ("time_nlgs", t.time_nlgs),
            ("time_nlgs_sweeps", t.time_nlgs_sweeps),
            ("time_update", t.time_update),
            ("time_total", t.time_total),
        ]);
        for (k, v) in items {
            d.set_item(k, v)?;
        }
        for (cause, n) in RejectionCause::ALL.iter().zip(t.rejections_by_cause) {
            d.set_item(format!("rejected_{}", cause.name()), n as f64)?;
        }
        Ok(d)
    }
}

/// The knobs of `P`'s section as dicts: `name`, `kind` ("float", "count", "flag", "choice" or
/// "vector2"), `choices` (the spellings of a choice, else empty), `default`, `unit`, `doc`,
/// `max` and `max_reason` (a count's upper bound and why, else None).
fn schema_dicts<P: ParamSection>(py: Python<'_>) -> PyResult<Vec<Bound<'_, PyDict>>> {
    P::specs()
        .iter()
        .map(|spec| {
            let d = PyDict::new(py);
            let (kind, choices): (&str, &[&str]) = match spec.kind {
                ParamKind::Float => ("float", &[]),
                ParamKind::Count => ("count", &[]),
                ParamKind::Flag => ("flag", &[]),
                ParamKind::Choice(names) => ("choice", names),
                ParamKind::Vector2 => ("vector2", &[]),
            };
            d.set_item("name", spec.name)?;
            d.set_item("kind", kind)?;
            d.set_item("choices", choices.to_vec())?;
            d.set_item("default", value_object(py, spec.default_value())?)?;
            d.set_item("unit", spec.unit)?;
            d.set_item("doc", spec.doc)?;
            d.set_item("max", spec.bound.map(|b| b.max))?;
            d.set_item("max_reason", spec.bound.map(|b| b.why))?;
            Ok(d)
        })
        .collect()
}

/// Every `[solver]` knob (see `schema_dicts`): the schema `grancd.SolverParams`, the TOML reader
/// and the configuration reference are built from.
#[pyfunction]
pub fn solver_param_schema(py: Python<'_>) -> PyResult<Vec<Bound<'_, PyDict>>> {
    schema_dicts::<SolverParams>(py)
}

/// Every `[contact]` knob (see `schema_dicts`): the friction coefficients.
#[pyfunction]
pub fn contact_param_schema(py: Python<'_>) -> PyResult<Vec<Bound<'_, PyDict>>> {
    schema_dicts::<ContactParams>(py)
}

/// Validate a `{name: value}` dictionary of solver knobs (no simulation is built); raises
/// `ConfigError` naming the first bad key.
#[pyfunction]
pub fn check_solver_params(py: Python<'_>, params: &Bound<'_, PyDict>) -> PyResult<()> {
    params_from_dict::<SolverParams>(params).map_err(|e| to_py_err(py, e))?;
    Ok(())
}

/// Validate a `{name: value}` dictionary of `[contact]` knobs; raises `ConfigError` naming the
/// first bad key.
#[pyfunction]
pub fn check_contact_params(py: Python<'_>, params: &Bound<'_, PyDict>) -> PyResult<()> {
    params_from_dict::<ContactParams>(params).map_err(|e| to_py_err(py, e))?;
    Ok(())
}
