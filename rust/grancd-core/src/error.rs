//! The one error type of the core. Every fallible public function returns [`Result`]; nothing in
//! the core panics on user input, so no panic can reach Python.

use std::fmt;

/// Errors raised by the core. The pyo3 layer maps [`GrancdError::InvalidParameter`] and
/// [`GrancdError::InvalidInput`] to `grancd.ConfigError`, every other variant to
/// `grancd.SolverError`.
#[derive(Debug, Clone, PartialEq)]
pub enum GrancdError {
    /// A scalar parameter outside its allowed range. `allowed` is written for a human,
    /// e.g. `"-1 < nu < 0.5"`.
    InvalidParameter {
        name: String,
        value: String,
        allowed: String,
    },
    /// Inconsistent array shapes, indices out of range, malformed meshes.
    InvalidInput(String),
    /// A deformation gradient with J = det F at or below the admissible minimum.
    ElementInverted {
        /// Time step at which it happened (`None` outside a time-stepping run).
        step: Option<u64>,
        /// Particle (body) index (`None` for a bare material evaluation).
        particle: Option<usize>,
        /// Element index inside the particle (`None` for a bare material evaluation).
        element: Option<usize>,
        jacobian: f64,
    },
    /// The sparse Cholesky factorisation of a particle's iteration matrix failed (not SPD).
    FactorisationFailed {
        step: Option<u64>,
        particle: Option<usize>,
        detail: String,
    },
    /// Newton's method did not reach its tolerance.
    NewtonNotConverged {
        step: Option<u64>,
        iterations: usize,
        residual: f64,
    },
    /// The contact solver did not reach its tolerance, or a local solve found no consistent branch.
    ContactNotConverged {
        step: Option<u64>,
        sweeps: usize,
        residual: f64,
        /// The worst contact: (candidate particle, candidate node, antagonist description).
        contact: Option<String>,
    },
    /// A free velocity far above the reference speed (an impact the step size cannot resolve);
    /// the step is rejected and cut (docs/method.md#step-control).
    VelocityBlowUp {
        step: Option<u64>,
        particle: usize,
        speed: f64,
        limit: f64,
    },
    /// A contact's local compliance W_nn is not positive (or not finite): the particles'
    /// boundary compliance is not positive definite at this state. The step is rejected and cut.
    CompliancePoorlyConditioned {
        step: Option<u64>,
        contact: String,
        w_nn: f64,
    },
    /// The step pushed a boundary node deeper into what it touches than the penetration guard
    /// allows, by more than `limit` in the step or to more than `2 limit` in all (measured on the
    /// end-of-step geometry); the step is rejected and cut.
    PenetrationCreated {
        step: Option<u64>,
        /// Where: candidate particle, node and antagonist, in words.
        contact: String,
        increase: f64,
        depth: f64,
        /// The depth the step's own frozen contact predicted (NaN: not in the contact set).
        predicted_depth: f64,
        limit: f64,
    },
}

pub type Result<T> = std::result::Result<T, GrancdError>;

impl GrancdError {
    /// Shorthand for [`GrancdError::InvalidParameter`].
    pub fn invalid_parameter(
        name: impl Into<String>,
        value: impl fmt::Display,
        allowed: impl Into<String>,
    ) -> Self {
        GrancdError::InvalidParameter {
            name: name.into(),
            value: value.to_string(),
            allowed: allowed.into(),
        }
    }

    /// True for errors caused by the caller's input (mapped to `ConfigError` in Python).
    pub fn is_input_error(&self) -> bool {
        matches!(
            self,
            GrancdError::InvalidParameter { .. } | GrancdError::InvalidInput(_)
        )
    }

    /// Attach the time step to an error that does not carry one yet.
    pub fn at_step(mut self, at: u64) -> Self {
        match &mut self {
            GrancdError::ElementInverted { step, .. }
            | GrancdError::FactorisationFailed { step, .. }
            | GrancdError::NewtonNotConverged { step, .. }
            | GrancdError::ContactNotConverged { step, .. }
            | GrancdError::VelocityBlowUp { step, .. }
            | GrancdError::PenetrationCreated { step, .. }
            | GrancdError::CompliancePoorlyConditioned { step, .. } => {
                step.get_or_insert(at);
            }
            GrancdError::InvalidParameter { .. } | GrancdError::InvalidInput(_) => {}
        }
        self
    }

    /// Attach the particle index to an error that does not carry one yet.
    pub fn in_particle(mut self, p: usize) -> Self {
        match &mut self {
            GrancdError::ElementInverted { particle, .. }
            | GrancdError::FactorisationFailed { particle, .. } => {
                particle.get_or_insert(p);
            }
            _ => {}
        }
        self
    }
}

fn at(step: &Option<u64>) -> String {
    step.map(|s| format!(" at step {s}")).unwrap_or_default()
}

impl fmt::Display for GrancdError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            GrancdError::InvalidParameter {
                name,
                value,
                allowed,
            } => write!(
                f,
                "invalid value for `{name}`: {value} (allowed: {allowed})"
            ),
            GrancdError::InvalidInput(msg) => write!(f, "invalid input: {msg}"),
            GrancdError::ElementInverted {
                step,
                particle,
                element,
                jacobian,
            } => {
                write!(f, "element inverted")?;
                if let Some(e) = element {
                    write!(f, ": element {e}")?;
                }
                if let Some(p) = particle {
                    write!(f, " of particle {p}")?;
                }
                write!(f, " has J = det F = {jacobian:.6e}{}", at(step))
            }
            GrancdError::FactorisationFailed {
                step,
                particle,
                detail,
            } => {
                write!(f, "Cholesky factorisation failed")?;
                if let Some(p) = particle {
                    write!(f, " for particle {p}")?;
                }
                write!(f, "{}: {detail}", at(step))
            }
            GrancdError::NewtonNotConverged {
                step,
                iterations,
                residual,
            } => write!(
                f,
                "Newton did not converge{} after {iterations} iterations (residual {residual:.3e})",
                at(step)
            ),
            GrancdError::ContactNotConverged {
                step,
                sweeps,
                residual,
                contact,
            } => {
                write!(
                    f,
                    "contact solver did not converge{} after {sweeps} sweeps (residual {residual:.3e})",
                    at(step)
                )?;
                if let Some(c) = contact {
                    write!(f, "; worst contact: {c}")?;
                }
                Ok(())
            }
            GrancdError::VelocityBlowUp {
                step,
                particle,
                speed,
                limit,
            } => write!(
                f,
                "free velocity of particle {particle} reached {speed:.3e} m/s{} (limit {limit:.3e} m/s): \
                 an impact the time step cannot resolve",
                at(step)
            ),
            GrancdError::CompliancePoorlyConditioned {
                step,
                contact,
                w_nn,
            } => write!(
                f,
                "{contact}: local compliance W_nn = {w_nn:e}{} (boundary compliance not positive \
                 definite)",
                at(step)
            ),
            GrancdError::PenetrationCreated {
                step,
                contact,
                increase,
                depth,
                predicted_depth,
                limit,
            } => {
                let predicted = if predicted_depth.is_nan() {
                    "the node was not in the step's contact set".to_string()
                } else {
                    format!("the step's linearised contact predicted {predicted_depth:.3e} m")
                };
                write!(
                    f,
                    "the step pushed {contact} {increase:.3e} m deeper, to {depth:.3e} m{} \
                     ({predicted}; penetration guard: {limit:.3e} m in a step, {:.3e} m in all)",
                    at(step),
                    2.0 * limit
                )
            }
        }
    }
}

impl std::error::Error for GrancdError {}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn messages_name_parameter_value_and_range() {
        let e = GrancdError::invalid_parameter("nu", 0.5, "-1 < nu < 0.5");
        assert_eq!(
            e.to_string(),
            "invalid value for `nu`: 0.5 (allowed: -1 < nu < 0.5)"
        );
        assert!(e.is_input_error());
    }

    #[test]
    fn context_is_attached_once() {
        let e = GrancdError::ElementInverted {
            step: None,
            particle: None,
            element: Some(7),
            jacobian: -0.1,
        }
        .in_particle(3)
        .at_step(12)
        .at_step(99);
        assert_eq!(
            e.to_string(),
            "element inverted: element 7 of particle 3 has J = det F = -1.000000e-1 at step 12"
        );
        assert!(!e.is_input_error());
    }
}
