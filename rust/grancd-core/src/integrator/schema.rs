//! The knobs of the native core, each declared once: name, kind, unit, one-line meaning, and how
//! it is read from and written into its parameter struct — [`SolverParams`] for the `[solver]`
//! section ([`SOLVER_PARAMS`]), [`ContactParams`] for `[contact]` ([`CONTACT_PARAMS`]). The
//! default of a knob is its value in the struct's `default()`, its allowed range is what the
//! struct's `validate` accepts. The Python binding builds `grancd.SolverParams` and the
//! `[contact]` section, reads configuration dictionaries and checks them from these tables, and
//! the documentation's configuration reference is generated from them: adding a knob is one
//! entry here plus its use.

use super::{ContactParams, Predictor, RegrowPolicy, SolverParams};
use crate::error::{GrancdError, Result};
use crate::solver::{ContactLaw, ConvergenceNorm, NlgsVariant, SweepDirection};

/// What values a knob takes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ParamKind {
    /// A real number.
    Float,
    /// A non-negative integer.
    Count,
    /// true or false.
    Flag,
    /// One of these spellings.
    Choice(&'static [&'static str]),
    /// A pair of real numbers.
    Vector2,
}

/// A knob's value.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ParamValue {
    Float(f64),
    Count(u64),
    Flag(bool),
    Choice(&'static str),
    Vector2([f64; 2]),
}

/// The upper bound of a count knob, with its reason.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct CountBound {
    pub max: u64,
    pub why: &'static str,
}

/// A parameter struct with a section of the configuration file.
pub trait ParamSection: Default + 'static {
    /// TOML table of its keys, the prefix of the key in error messages.
    const SECTION: &'static str;
    /// Its knobs.
    fn specs() -> &'static [ParamSpec<Self>];
    /// Range checks of every knob (and between knobs); errors name the key.
    fn validate(&self) -> Result<()>;
}

impl ParamSection for SolverParams {
    const SECTION: &'static str = "solver";
    fn specs() -> &'static [ParamSpec<Self>] {
        SOLVER_PARAMS
    }
    fn validate(&self) -> Result<()> {
        SolverParams::validate(self)
    }
}

impl ParamSection for ContactParams {
    const SECTION: &'static str = "contact";
    fn specs() -> &'static [ParamSpec<Self>] {
        CONTACT_PARAMS
    }
    fn validate(&self) -> Result<()> {
        ContactParams::validate(self)
    }
}

/// One knob of the parameter struct `P` (its key: `P::SECTION.name`).
pub struct ParamSpec<P: 'static = SolverParams> {
    /// Key in the section (for `[solver]`, the field of `grancd.SolverParams`).
    pub name: &'static str,
    pub kind: ParamKind,
    /// SI unit, "—" for dimensionless values.
    pub unit: &'static str,
    /// One-line meaning.
    pub doc: &'static str,
    /// A count's largest value and why: a slip (three zeros too many, a value in the wrong unit)
    /// is then an error naming the key, not an allocation that fails or a run that never ends.
    pub bound: Option<CountBound>,
    get: fn(&P) -> ParamValue,
    /// Writes a value of the right kind (a `Choice` already checked against the spellings).
    put: fn(&mut P, ParamValue),
}

impl<P> std::fmt::Debug for ParamSpec<P> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ParamSpec")
            .field("name", &self.name)
            .field("kind", &self.kind)
            .finish()
    }
}

impl<P: ParamSection> ParamSpec<P> {
    /// The knob's value in `params`.
    pub fn get(&self, params: &P) -> ParamValue {
        (self.get)(params)
    }

    /// The knob's default (its value in `P::default()`).
    pub fn default_value(&self) -> ParamValue {
        self.get(&P::default())
    }

    /// Write `value` into `params`; a value of another kind, an unknown spelling or a count
    /// above its bound is an error naming the key (the other ranges are `P::validate`'s).
    pub fn set(&self, params: &mut P, value: ParamValue) -> Result<()> {
        if let (Some(b), ParamValue::Count(n)) = (self.bound, value) {
            if n > b.max {
                return Err(GrancdError::invalid_parameter(
                    self.key(),
                    n,
                    format!(
                        "integer 0 <= {} <= {}; the upper bound: {}",
                        self.key(),
                        b.max,
                        b.why
                    ),
                ));
            }
        }
        let value = match (self.kind, value) {
            (ParamKind::Float, ParamValue::Float(_))
            | (ParamKind::Count, ParamValue::Count(_))
            | (ParamKind::Flag, ParamValue::Flag(_))
            | (ParamKind::Vector2, ParamValue::Vector2(_)) => value,
            (ParamKind::Float, ParamValue::Count(n)) => ParamValue::Float(n as f64),
            (ParamKind::Choice(names), ParamValue::Choice(s)) => {
                let name = names
                    .iter()
                    .find(|&&n| n == s)
                    .ok_or_else(|| GrancdError::invalid_parameter(self.key(), s, self.allowed()))?;
                ParamValue::Choice(name)
            }
            (_, other) => {
                return Err(GrancdError::invalid_parameter(
                    self.key(),
                    format!("{other:?}"),
                    self.allowed(),
                ))
            }
        };
        (self.put)(params, value);
        Ok(())
    }

    /// `<section>.<name>`, as errors name it.
    pub fn key(&self) -> String {
        format!("{}.{}", P::SECTION, self.name)
    }

    /// What the kind admits, in words (the range is the validator's).
    pub fn allowed(&self) -> String {
        match self.kind {
            ParamKind::Float => "a number".into(),
            ParamKind::Count => "a non-negative integer".into(),
            ParamKind::Flag => "true or false".into(),
            ParamKind::Vector2 => "a pair of numbers".into(),
            ParamKind::Choice(names) => {
                let quoted: Vec<String> = names.iter().map(|n| format!("\"{n}\"")).collect();
                format!("one of {}", quoted.join(", "))
            }
        }
    }
}

/// The `[solver]` knob called `name`, if any.
pub fn param_spec(name: &str) -> Option<&'static ParamSpec> {
    find_spec::<SolverParams>(name)
}

/// The knob of `P`'s section called `name`, if any.
pub fn find_spec<P: ParamSection>(name: &str) -> Option<&'static ParamSpec<P>> {
    P::specs().iter().find(|s| s.name == name)
}

/// `P` from `(name, value)` pairs by the schema, then validated: an unknown name, a value of the
/// wrong kind or out of range is an error naming the key (`P::SECTION.name`).
pub fn params_from_values<P: ParamSection>(
    values: impl IntoIterator<Item = (String, ParamValue)>,
) -> Result<P> {
    let mut p = P::default();
    for (name, value) in values {
        let spec = find_spec::<P>(&name).ok_or_else(|| unknown_key::<P>(&name))?;
        spec.set(&mut p, value)?;
    }
    p.validate()?;
    Ok(p)
}

/// The error for a key that `P`'s section does not have.
pub fn unknown_key<P: ParamSection>(name: &str) -> GrancdError {
    let names: Vec<&str> = P::specs().iter().map(|s| s.name).collect();
    GrancdError::invalid_parameter(
        format!("{}.{name}", P::SECTION),
        "(unknown key)",
        format!("one of {}", names.join(", ")),
    )
}

/// An option with fixed spellings.
trait Named: Sized + Copy + 'static {
    const NAMES: &'static [&'static str];
    fn name(self) -> &'static str;
    fn from_name(name: &str) -> Self;
}

impl Named for ContactLaw {
    const NAMES: &'static [&'static str] = &["gap_sgr", "iqs"];
    fn name(self) -> &'static str {
        match self {
            ContactLaw::GapSgr => "gap_sgr",
            ContactLaw::Iqs => "iqs",
        }
    }
    fn from_name(name: &str) -> Self {
        match name {
            "iqs" => ContactLaw::Iqs,
            _ => ContactLaw::GapSgr,
        }
    }
}

impl Named for ConvergenceNorm {
    const NAMES: &'static [&'static str] = &["quad", "maxm", "qm16"];
    fn name(self) -> &'static str {
        match self {
            ConvergenceNorm::Quad => "quad",
            ConvergenceNorm::Maxm => "maxm",
            ConvergenceNorm::QuadMaxm16 => "qm16",
        }
    }
    fn from_name(name: &str) -> Self {
        match name {
            "maxm" => ConvergenceNorm::Maxm,
            "qm16" => ConvergenceNorm::QuadMaxm16,
            _ => ConvergenceNorm::Quad,
        }
    }
}

impl Named for Predictor {
    const NAMES: &'static [&'static str] = &["constant", "adaptive"];
    fn name(self) -> &'static str {
        match self {
            Predictor::Constant => "constant",
            Predictor::Adaptive => "adaptive",
        }
    }
    fn from_name(name: &str) -> Self {
        match name {
            "adaptive" => Predictor::Adaptive,
            _ => Predictor::Constant,
        }
    }
}

impl Named for SweepDirection {
    const NAMES: &'static [&'static str] = &["forward", "backward", "alternating"];
    fn name(self) -> &'static str {
        match self {
            SweepDirection::Forward => "forward",
            SweepDirection::Backward => "backward",
            SweepDirection::Alternating => "alternating",
        }
    }
    fn from_name(name: &str) -> Self {
        match name {
            "forward" => SweepDirection::Forward,
            "backward" => SweepDirection::Backward,
            _ => SweepDirection::Alternating,
        }
    }
}

impl Named for RegrowPolicy {
    const NAMES: &'static [&'static str] = &["steps", "backoff"];
    fn name(self) -> &'static str {
        match self {
            RegrowPolicy::Steps => "steps",
            RegrowPolicy::Backoff => "backoff",
        }
    }
    fn from_name(name: &str) -> Self {
        match name {
            "backoff" => RegrowPolicy::Backoff,
            _ => RegrowPolicy::Steps,
        }
    }
}

impl Named for NlgsVariant {
    const NAMES: &'static [&'static str] = &["pair_block", "plain"];
    fn name(self) -> &'static str {
        match self {
            NlgsVariant::PairBlock => "pair_block",
            NlgsVariant::Plain => "plain",
        }
    }
    fn from_name(name: &str) -> Self {
        match name {
            "plain" => NlgsVariant::Plain,
            _ => NlgsVariant::PairBlock,
        }
    }
}

macro_rules! float {
    ($name:literal, $unit:literal, $doc:literal, $($f:ident).+) => {
        ParamSpec {
            name: $name,
            kind: ParamKind::Float,
            unit: $unit,
            doc: $doc,
            bound: None,
            get: |p| ParamValue::Float(p.$($f).+),
            put: |p, v| if let ParamValue::Float(x) = v { p.$($f).+ = x },
        }
    };
}

macro_rules! count {
    ($name:literal, $unit:literal, $doc:literal, $($f:ident).+, max $max:expr, $why:literal) => {
        ParamSpec {
            name: $name,
            kind: ParamKind::Count,
            unit: $unit,
            doc: $doc,
            bound: Some(CountBound { max: $max, why: $why }),
            get: |p| ParamValue::Count(p.$($f).+ as u64),
            put: |p, v| if let ParamValue::Count(n) = v { p.$($f).+ = n as _ },
        }
    };
}

macro_rules! flag {
    ($name:literal, $doc:literal, $($f:ident).+) => {
        ParamSpec {
            name: $name,
            kind: ParamKind::Flag,
            unit: "—",
            doc: $doc,
            bound: None,
            get: |p| ParamValue::Flag(p.$($f).+),
            put: |p, v| if let ParamValue::Flag(b) = v { p.$($f).+ = b },
        }
    };
}

macro_rules! choice {
    ($name:literal, $doc:literal, $ty:ty, $($f:ident).+) => {
        ParamSpec {
            name: $name,
            kind: ParamKind::Choice(<$ty as Named>::NAMES),
            unit: "—",
            doc: $doc,
            bound: None,
            get: |p| ParamValue::Choice(p.$($f).+.name()),
            put: |p, v| if let ParamValue::Choice(s) = v { p.$($f).+ = <$ty>::from_name(s) },
        }
    };
}

/// Steps of a run (the paper's ≈ 10^5): 10^9 steps at ≥ 1 ms each are ≥ 11 days of computing.
const MAX_STEPS: u64 = 1_000_000_000;

/// Every `[contact]` knob: the Coulomb coefficients.
pub static CONTACT_PARAMS: &[ParamSpec<ContactParams>] = &[
    float!(
        "friction",
        "—",
        "Coulomb coefficient μ_f between particles",
        friction
    ),
    float!(
        "wall_friction",
        "—",
        "Coulomb coefficient between particles and the box walls",
        wall_friction
    ),
];

/// Every solver knob, in the order of `grancd.SolverParams`.
pub static SOLVER_PARAMS: &[ParamSpec] = &[
    float!("dt", "s", "time step h", dt),
    float!("theta", "—", "θ of the Moreau–Jean scheme", theta),
    float!(
        "newton_tol_v",
        "—",
        "Newton: scaled velocity-change tolerance",
        newton_tol_v
    ),
    float!(
        "newton_tol_r",
        "—",
        "Newton: scaled residual tolerance",
        newton_tol_r
    ),
    count!(
        "newton_max_iter",
        "—",
        "Newton iterations before the step is cut",
        newton_max_iter,
        max 1000,
        "Newton takes about 5 iterations per step here; a step needing 1000 does not converge"
    ),
    float!(
        "newton_v_ref",
        "m/s",
        "velocity scale of the velocity test; 0: the wall speed",
        newton_v_ref
    ),
    float!(
        "j_min",
        "—",
        "smallest element J a Newton update may produce (backtracking)",
        j_min
    ),
    flag!(
        "full_newton",
        "refactorise every particle at every iteration (reference)",
        full_newton
    ),
    float!(
        "refresh_delta_f",
        "—",
        "refresh when max |F − F_ref| over elements exceeds this",
        refresh_delta_f
    ),
    count!(
        "refresh_every",
        "steps",
        "refresh an iteration matrix at least this often",
        refresh_every,
        max MAX_STEPS,
        "a count of steps; no run has 10^9 of them"
    ),
    float!(
        "refresh_contraction",
        "—",
        "refresh a particle whose update contracts less",
        refresh_contraction
    ),
    flag!(
        "inexact_newton",
        "loose contact tolerance while the bulk residual is large",
        inexact_newton
    ),
    choice!(
        "predictor",
        "Newton start: v_n, or v_n + α(v_n − v_{n−1}) with α fitted per particle",
        Predictor,
        predictor
    ),
    flag!(
        "reversed_start",
        "if v_n inverts an element, start Newton toward the velocity that keeps q_n (else cut)",
        reversed_start
    ),
    choice!(
        "contact_law",
        "how the gap enters the normal velocity (see Method)",
        ContactLaw,
        contact_law
    ),
    float!(
        "gap_scale",
        "—",
        "multiplier of the gap term g/h",
        gap_scale
    ),
    float!(
        "alert_distance",
        "m",
        "detection alert distance; 0: ¼ shortest boundary segment",
        alert_distance
    ),
    flag!(
        "symmetric_detection",
        "detect both directions of every particle pair",
        symmetric_detection
    ),
    float!(
        "concave_vertex_turn",
        "rad",
        "hold nodes near a vertex turning inward this much against both segments; 0: off",
        concave_vertex_turn
    ),
    float!(
        "dt_min_factor",
        "—",
        "smallest step as a fraction of dt",
        dt_min_factor
    ),
    count!(
        "dt_regrow_after",
        "steps",
        "good steps before a cut step grows; 0: whole intervals",
        dt_regrow_after,
        max MAX_STEPS,
        "a count of steps; no run has 10^9 of them"
    ),
    float!(
        "dt_regrow_factor",
        "—",
        "growth factor of a cut step",
        dt_regrow_factor
    ),
    choice!(
        "dt_regrow",
        "regrowth: steps (dt_regrow_after good steps), or backoff (whole intervals, learnt wait)",
        RegrowPolicy,
        dt_regrow
    ),
    float!(
        "max_velocity_ratio",
        "—",
        "free-velocity blow-up limit, relative to the speeds",
        max_velocity_ratio
    ),
    float!(
        "penetration_guard",
        "—",
        "largest penetration a step may add / shortest segment",
        penetration_guard
    ),
    ParamSpec {
        name: "gravity",
        kind: ParamKind::Vector2,
        unit: "m/s²",
        doc: "body force per unit mass, (g_x, g_y)",
        bound: None,
        get: |p| ParamValue::Vector2(p.gravity),
        put: |p, v| {
            if let ParamValue::Vector2(g) = v {
                p.gravity = g
            }
        },
    },
    float!(
        "nlgs_tol",
        "—",
        "tolerance of the contact solver's convergence norm",
        nlgs.tol
    ),
    count!(
        "nlgs_max_sweeps",
        "sweeps",
        "Gauss–Seidel sweeps per contact solve",
        nlgs.max_sweeps,
        max 1_000_000,
        "a sweep visits every contact: 10^6 sweeps are minutes per step for a few disks"
    ),
    count!(
        "nlgs_check_every",
        "sweeps",
        "convergence is checked every this many sweeps",
        nlgs.check_every,
        max 1_000_000,
        "a check every 10^6 sweeps is never reached (see nlgs_max_sweeps)"
    ),
    float!(
        "nlgs_relaxation",
        "—",
        "relaxation ω of the Gauss–Seidel update",
        nlgs.relaxation
    ),
    choice!(
        "nlgs_norm",
        "convergence norm of the contact solver",
        ConvergenceNorm,
        nlgs.norm
    ),
    flag!(
        "nlgs_shuffle",
        "shuffle the order of the pairs at every sweep",
        nlgs.shuffle
    ),
    count!(
        "nlgs_seed",
        "—",
        "seed of the shuffle (re-seeded at every solve)",
        nlgs.seed,
        max u64::MAX,
        "the seed is a 64-bit unsigned integer"
    ),
    choice!(
        "nlgs_direction",
        "sweep direction",
        SweepDirection,
        nlgs.direction
    ),
    choice!(
        "nlgs_variant",
        "one local solve per contact, or per particle pair with inner sweeps",
        NlgsVariant,
        nlgs.variant
    ),
    count!(
        "nlgs_max_inner_sweeps",
        "sweeps",
        "pair-block variant: inner sweeps per pair update",
        nlgs.max_inner_sweeps,
        max 10_000,
        "sweeps of one contact pair per outer sweep"
    ),
    float!(
        "nlgs_inner_tol_factor",
        "—",
        "pair-block variant: inner tolerance relative to nlgs_tol",
        nlgs.inner_tol_factor
    ),
    count!(
        "nlgs_inexact_check_every",
        "sweeps",
        "a solve looser than nlgs_tol is checked every this many sweeps",
        inexact_check_every,
        max 1_000_000,
        "a check every 10^6 sweeps is never reached (see nlgs_max_sweeps)"
    ),
    flag!(
        "nlgs_parallel",
        "colour the pair graph and sweep each colour in parallel",
        nlgs.parallel
    ),
];

#[cfg(test)]
mod tests {
    use super::*;

    fn reads_back_what_was_written<P: ParamSection>() {
        let mut p = P::default();
        for spec in P::specs() {
            let v = match spec.kind {
                ParamKind::Float => ParamValue::Float(0.375),
                ParamKind::Count => ParamValue::Count(7),
                ParamKind::Flag => {
                    ParamValue::Flag(!matches!(spec.default_value(), ParamValue::Flag(true)))
                }
                ParamKind::Choice(names) => {
                    let default = spec.default_value();
                    let other = names.iter().find(|&&n| ParamValue::Choice(n) != default);
                    ParamValue::Choice(other.expect("a choice has two spellings"))
                }
                ParamKind::Vector2 => ParamValue::Vector2([0.5, -9.81]),
            };
            spec.set(&mut p, v).unwrap();
            assert_eq!(spec.get(&p), v, "{}", spec.name);
            assert_ne!(
                spec.get(&p),
                spec.default_value(),
                "{} is not wired",
                spec.name
            );
        }
    }

    #[test]
    fn every_knob_reads_back_what_was_written() {
        reads_back_what_was_written::<SolverParams>();
        reads_back_what_was_written::<ContactParams>();
    }

    #[test]
    fn contact_keys_are_read_validated_and_named_by_their_section() {
        let p: ContactParams = params_from_values([
            ("friction".to_string(), ParamValue::Float(0.8)),
            ("wall_friction".to_string(), ParamValue::Count(1)),
        ])
        .unwrap();
        assert_eq!((p.friction, p.wall_friction), (0.8, 1.0));
        let err = params_from_values::<ContactParams>([(
            "friction".to_string(),
            ParamValue::Float(-0.5),
        )])
        .unwrap_err();
        assert_eq!(
            err.to_string(),
            "invalid value for `contact.friction`: -0.5 (allowed: 0 <= contact.friction, finite)"
        );
        let err =
            params_from_values::<ContactParams>([("dt".to_string(), ParamValue::Float(1e-4))])
                .unwrap_err();
        assert_eq!(
            err.to_string(),
            "invalid value for `contact.dt`: (unknown key) (allowed: one of friction, \
             wall_friction)"
        );
    }

    #[test]
    fn names_are_unique_and_wrong_kinds_are_named() {
        let names: Vec<&str> = SOLVER_PARAMS
            .iter()
            .map(|s| s.name)
            .chain(CONTACT_PARAMS.iter().map(|s| s.name))
            .collect();
        for (i, a) in names.iter().enumerate() {
            assert!(names[i + 1..].iter().all(|b| b != a), "{a}");
        }
        let mut p = SolverParams::default();
        let err = param_spec("contact_law")
            .unwrap()
            .set(&mut p, ParamValue::Choice("sticky"))
            .unwrap_err();
        assert_eq!(
            err.to_string(),
            "invalid value for `solver.contact_law`: sticky (allowed: one of \"gap_sgr\", \"iqs\")"
        );
        let err = param_spec("dt")
            .unwrap()
            .set(&mut p, ParamValue::Flag(true))
            .unwrap_err();
        assert!(err.to_string().contains("solver.dt"), "{err}");
        // an integer is a number
        param_spec("dt")
            .unwrap()
            .set(&mut p, ParamValue::Count(1))
            .unwrap();
        assert_eq!(p.dt, 1.0);
    }

    #[test]
    fn every_count_has_a_bound_with_its_reason_and_only_counts_have_one() {
        let mut p = SolverParams::default();
        for spec in SOLVER_PARAMS {
            match (spec.kind, spec.bound) {
                (ParamKind::Count, Some(b)) => {
                    assert!(b.why.len() > 20, "{}", spec.name);
                    spec.set(&mut p, ParamValue::Count(b.max)).unwrap();
                    if b.max < u64::MAX {
                        let err = spec
                            .set(&mut p, ParamValue::Count(b.max + 1))
                            .unwrap_err()
                            .to_string();
                        let expected = format!(
                            "invalid value for `solver.{}`: {} (allowed: integer 0 <= \
                             solver.{} <= {}; the upper bound: {})",
                            spec.name,
                            b.max + 1,
                            spec.name,
                            b.max,
                            b.why
                        );
                        assert_eq!(err, expected);
                    }
                }
                (ParamKind::Count, None) => panic!("{} has no bound", spec.name),
                (_, bound) => assert_eq!(bound, None, "{}", spec.name),
            }
        }
    }
}
