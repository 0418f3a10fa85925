//! The checkpoint format: a [`SystemState`] as named flat arrays (what an `.npz` file or
//! any array store holds) with a format version, and back. The version changes whenever the
//! arrays change meaning, so that a checkpoint written by another grancd is refused with a
//! message instead of being resumed wrongly.

use super::{Backoff, ParticleState, RefreshState, SystemState};
use crate::contact::{ContactKey, Wall};
use crate::error::{GrancdError, Result};

/// Version of the checkpoint arrays this grancd writes and reads.
pub const CHECKPOINT_FORMAT: i64 = 2;

/// The formats [`SystemState::from_flat`] reads: 1 lacks the velocity increments (a run resumed
/// from it predicts from v_n for its first two steps), 2 has them.
pub const READABLE_FORMATS: [i64; 2] = [1, 2];

/// Columns of a warm-start key row: candidate, boundary node, antagonist particle (−1 for a
/// wall), wall (−1 for a particle, −2 for the second contact of a node at a concave vertex).
pub const WARM_KEY_COLUMNS: usize = 4;
/// The wall column of a warm-start key that is the second contact of its node at a concave
/// vertex (`ContactKey::second`; a particle contact, so it has no wall).
const SECOND_CONTACT: i64 = -2;

/// Columns of a wall row: point (2), inward normal (2), velocity (2), friction.
pub const WALL_COLUMNS: usize = 7;

/// A [`SystemState`] as flat arrays. Per-particle arrays are concatenated and sliced by
/// their offsets (`n_particles + 1` entries); row arrays are row-major.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Checkpoint {
    /// `[CHECKPOINT_FORMAT]` of the grancd that wrote it (empty: written before versions, with
    /// the arrays of format 1).
    pub format: Vec<i64>,
    pub positions: Vec<f64>,
    pub velocities: Vec<f64>,
    pub dof_offsets: Vec<i64>,
    /// Where each particle's iteration matrix was assembled (`refresh_valid` = 0: none yet).
    pub refresh_positions: Vec<f64>,
    pub refresh_offsets: Vec<i64>,
    pub refresh_h: Vec<f64>,
    pub refresh_theta: Vec<f64>,
    pub refresh_step: Vec<i64>,
    pub refresh_valid: Vec<i8>,
    /// The last accepted velocity increments of each particle, newest first (0, 1 or 2 vectors
    /// of its DOFs; format 2 on, empty with empty offsets before).
    pub increments: Vec<f64>,
    pub increment_offsets: Vec<i64>,
    /// `WARM_KEY_COLUMNS` per warm-start entry, and its (tangential, normal) impulse.
    pub warm_keys: Vec<i64>,
    pub warm_impulses: Vec<f64>,
    /// `WALL_COLUMNS` per wall.
    pub walls: Vec<f64>,
    /// `[time, dt]` and `[step, good steps since the last cut, backoff wait, backoff growing]`
    /// (checkpoints written before the backoff policy hold the first two).
    pub clock: Vec<f64>,
    pub counters: Vec<i64>,
}

fn corrupt(what: &str) -> GrancdError {
    GrancdError::InvalidInput(format!("checkpoint is corrupt: {what}"))
}

/// Index range `offsets[p]..offsets[p + 1]` into an array of `len` entries.
fn slice_range(
    offsets: &[i64],
    p: usize,
    len: usize,
    name: &str,
) -> Result<std::ops::Range<usize>> {
    let (a, b) = (offsets[p], offsets[p + 1]);
    if a < 0 || b < a || b as usize > len {
        return Err(corrupt(&format!("`{name}` out of range at particle {p}")));
    }
    Ok(a as usize..b as usize)
}

fn non_negative(x: i64, name: &str) -> Result<u64> {
    u64::try_from(x).map_err(|_| corrupt(&format!("negative `{name}` ({x})")))
}

impl SystemState {
    /// The state as flat arrays, stamped with [`CHECKPOINT_FORMAT`].
    pub fn to_flat(&self) -> Checkpoint {
        let n = self.particles.len();
        let mut f = Checkpoint {
            format: vec![CHECKPOINT_FORMAT],
            dof_offsets: vec![0],
            refresh_offsets: vec![0],
            increment_offsets: vec![0],
            refresh_h: vec![0.0; n],
            refresh_theta: vec![0.0; n],
            refresh_step: vec![0; n],
            refresh_valid: vec![0; n],
            clock: vec![self.time, self.dt],
            counters: vec![
                self.step as i64,
                self.good_steps_since_cut as i64,
                self.backoff.wait as i64,
                self.backoff.growing as i64,
            ],
            ..Default::default()
        };
        for (p, ps) in self.particles.iter().enumerate() {
            f.positions.extend_from_slice(&ps.positions);
            f.velocities.extend_from_slice(&ps.velocities);
            f.dof_offsets.push(f.positions.len() as i64);
            if let Some(r) = &ps.refresh {
                f.refresh_positions.extend_from_slice(&r.positions);
                f.refresh_h[p] = r.h;
                f.refresh_theta[p] = r.theta;
                f.refresh_step[p] = r.step as i64;
                f.refresh_valid[p] = 1;
            }
            f.refresh_offsets.push(f.refresh_positions.len() as i64);
            f.increments.extend_from_slice(&ps.increments);
            f.increment_offsets.push(f.increments.len() as i64);
        }
        for (k, g) in &self.warm_start {
            f.warm_keys.extend([
                k.candidate as i64,
                k.node as i64,
                k.antagonist_particle.map_or(-1, |a| a as i64),
                match (k.second, k.wall) {
                    (true, _) => SECOND_CONTACT,
                    (false, w) => w.map_or(-1, |w| w as i64),
                },
            ]);
            f.warm_impulses.extend(g);
        }
        for w in &self.walls {
            f.walls.extend([
                w.point[0],
                w.point[1],
                w.normal[0],
                w.normal[1],
                w.velocity[0],
                w.velocity[1],
                w.friction,
            ]);
        }
        f
    }

    /// The state of flat arrays written by [`SystemState::to_flat`] of this format;
    /// another format, or arrays whose sizes disagree, are an error that says so.
    pub fn from_flat(f: &Checkpoint) -> Result<Self> {
        // written before checkpoints carried a version: those arrays are format 1's
        let format = match f.format.as_slice() {
            [] => 1,
            [v] if READABLE_FORMATS.contains(v) => *v,
            other => {
                return Err(GrancdError::InvalidInput(format!(
                    "checkpoint format {other:?}; this grancd reads formats {READABLE_FORMATS:?} \
                     only (resume the run with the grancd that wrote it, or start it again)"
                )))
            }
        };
        let n = f.refresh_h.len();
        let increments_consistent = if format >= 2 {
            f.increment_offsets.len() == n + 1
        } else {
            f.increments.is_empty() && f.increment_offsets.is_empty()
        };
        let consistent = f.dof_offsets.len() == n + 1
            && f.refresh_offsets.len() == n + 1
            && f.refresh_theta.len() == n
            && f.refresh_step.len() == n
            && f.refresh_valid.len() == n
            && f.positions.len() == f.velocities.len()
            && f.warm_keys.len() % WARM_KEY_COLUMNS == 0
            && f.warm_impulses.len() * WARM_KEY_COLUMNS == 2 * f.warm_keys.len()
            && f.walls.len() % WALL_COLUMNS == 0
            && f.clock.len() == 2
            && (f.counters.len() == 2 || f.counters.len() == 4)
            && increments_consistent;
        if !consistent {
            return Err(corrupt("its arrays have inconsistent sizes"));
        }
        let mut particles = Vec::with_capacity(n);
        for p in 0..n {
            let r = slice_range(&f.dof_offsets, p, f.positions.len(), "dof_offsets")?;
            let rr = slice_range(
                &f.refresh_offsets,
                p,
                f.refresh_positions.len(),
                "refresh_offsets",
            )?;
            let refresh = if f.refresh_valid[p] != 0 {
                Some(RefreshState {
                    positions: f.refresh_positions[rr].to_vec(),
                    h: f.refresh_h[p],
                    theta: f.refresh_theta[p],
                    step: non_negative(f.refresh_step[p], "refresh_step")?,
                })
            } else {
                None
            };
            let increments = if format >= 2 {
                let ri = slice_range(
                    &f.increment_offsets,
                    p,
                    f.increments.len(),
                    "increment_offsets",
                )?;
                f.increments[ri].to_vec()
            } else {
                Vec::new()
            };
            particles.push(ParticleState {
                positions: f.positions[r.clone()].to_vec(),
                velocities: f.velocities[r].to_vec(),
                refresh,
                increments,
            });
        }
        let index = |x: i64, name: &str| non_negative(x, name).map(|v| v as usize);
        let optional = |x: i64, name: &str| -> Result<Option<usize>> {
            if x == -1 {
                Ok(None)
            } else {
                index(x, name).map(Some)
            }
        };
        let warm_start = f
            .warm_keys
            .chunks(WARM_KEY_COLUMNS)
            .zip(f.warm_impulses.chunks(2))
            .map(|(k, g)| {
                Ok((
                    ContactKey {
                        candidate: index(k[0], "warm_keys candidate")?,
                        node: index(k[1], "warm_keys node")?,
                        antagonist_particle: optional(k[2], "warm_keys antagonist")?,
                        wall: match k[3] {
                            SECOND_CONTACT => None,
                            w => optional(w, "warm_keys wall")?,
                        },
                        second: k[3] == SECOND_CONTACT,
                    },
                    [g[0], g[1]],
                ))
            })
            .collect::<Result<Vec<_>>>()?;
        let walls = f
            .walls
            .chunks(WALL_COLUMNS)
            .map(|w| Wall::new([w[0], w[1]], [w[2], w[3]], [w[4], w[5]])?.with_friction(w[6]))
            .collect::<Result<Vec<_>>>()?;
        Ok(SystemState {
            particles,
            warm_start,
            walls,
            time: f.clock[0],
            step: non_negative(f.counters[0], "step")?,
            dt: f.clock[1],
            good_steps_since_cut: non_negative(f.counters[1], "good steps since the last cut")?,
            backoff: match f.counters.get(2..4) {
                Some(&[wait, growing]) => Backoff {
                    wait: non_negative(wait, "backoff wait")?,
                    growing: growing != 0,
                },
                _ => Backoff::default(),
            },
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn state() -> SystemState {
        SystemState {
            particles: vec![
                ParticleState {
                    positions: vec![0.0, 1.0, 2.0, 3.0],
                    velocities: vec![0.5, -0.5, 0.25, 0.0],
                    refresh: Some(RefreshState {
                        positions: vec![0.1, 1.1, 2.1, 3.1],
                        h: 1e-4,
                        theta: 0.5,
                        step: 7,
                    }),
                    increments: vec![0.01, 0.0, -0.02, 0.0, -0.01, 0.0, 0.02, 0.0],
                },
                ParticleState {
                    positions: vec![4.0, 5.0],
                    velocities: vec![0.0, 1.0],
                    refresh: None,
                    increments: vec![0.5, 0.25],
                },
            ],
            warm_start: vec![
                (
                    ContactKey {
                        candidate: 1,
                        node: 0,
                        antagonist_particle: Some(0),
                        wall: None,
                        second: false,
                    },
                    [0.1, 2.0],
                ),
                (
                    ContactKey {
                        candidate: 0,
                        node: 1,
                        antagonist_particle: None,
                        wall: Some(3),
                        second: false,
                    },
                    [0.0, 1.5],
                ),
                (
                    ContactKey {
                        candidate: 1,
                        node: 0,
                        antagonist_particle: Some(0),
                        wall: None,
                        second: true,
                    },
                    [0.0, 0.5],
                ),
            ],
            walls: vec![Wall::new([0.0, 0.0], [0.0, 1.0], [0.0, 0.035])
                .unwrap()
                .with_friction(0.3)
                .unwrap()],
            time: 0.25,
            step: 12,
            dt: 1e-4,
            good_steps_since_cut: 3,
            backoff: Backoff {
                wait: 4,
                growing: true,
            },
        }
    }

    #[test]
    fn a_checkpoint_without_the_backoff_state_reads_its_default() {
        let mut f = state().to_flat();
        assert_eq!(f.counters, vec![12, 3, 4, 1]);
        f.counters.truncate(2);
        let expected = SystemState {
            backoff: Backoff::default(),
            ..state()
        };
        assert_eq!(SystemState::from_flat(&f).unwrap(), expected);
        f.counters.push(1);
        let e = SystemState::from_flat(&f).unwrap_err().to_string();
        assert!(e.contains("inconsistent sizes"), "{e}");
    }

    #[test]
    fn flat_arrays_round_trip_exactly() {
        let s = state();
        let f = s.to_flat();
        assert_eq!(f.format, vec![CHECKPOINT_FORMAT]);
        assert_eq!(f.dof_offsets, vec![0, 4, 6]);
        assert_eq!(f.refresh_offsets, vec![0, 4, 4]);
        assert_eq!(f.increment_offsets, vec![0, 8, 10]);
        assert_eq!(f.warm_keys, vec![1, 0, 0, -1, 0, 1, -1, 3, 1, 0, 0, -2]);
        assert_eq!(f.walls.len(), WALL_COLUMNS);
        assert_eq!(SystemState::from_flat(&f).unwrap(), s);
    }

    #[test]
    fn another_format_is_refused_with_its_version() {
        let mut f = state().to_flat();
        f.format = vec![CHECKPOINT_FORMAT + 1];
        let e = SystemState::from_flat(&f).unwrap_err().to_string();
        assert!(e.contains("checkpoint format [3]"), "{e}");
        assert!(e.contains("reads formats [1, 2]"), "{e}");
    }

    #[test]
    fn format_1_is_read_without_velocity_increments() {
        let mut f = state().to_flat();
        f.increments.clear();
        f.increment_offsets.clear();
        let mut expected = state();
        expected
            .particles
            .iter_mut()
            .for_each(|p| p.increments.clear());
        // an unversioned checkpoint has format 1's arrays
        for format in [vec![], vec![1]] {
            f.format = format;
            assert_eq!(SystemState::from_flat(&f).unwrap(), expected);
        }
        // format 2 must carry them
        f.format = vec![2];
        let e = SystemState::from_flat(&f).unwrap_err().to_string();
        assert!(e.contains("inconsistent sizes"), "{e}");
    }

    #[test]
    fn corrupt_arrays_are_named() {
        let mut f = state().to_flat();
        f.dof_offsets[1] = 40;
        let e = SystemState::from_flat(&f).unwrap_err().to_string();
        assert!(
            e.contains("`dof_offsets` out of range at particle 0"),
            "{e}"
        );
        let mut f = state().to_flat();
        f.warm_keys[0] = -2;
        let e = SystemState::from_flat(&f).unwrap_err().to_string();
        assert!(e.contains("negative `warm_keys candidate` (-2)"), "{e}");
        let mut f = state().to_flat();
        f.increment_offsets[2] = 11;
        let e = SystemState::from_flat(&f).unwrap_err().to_string();
        assert!(
            e.contains("`increment_offsets` out of range at particle 1"),
            "{e}"
        );
        let mut f = state().to_flat();
        f.clock.push(1.0);
        let e = SystemState::from_flat(&f).unwrap_err().to_string();
        assert!(e.contains("inconsistent sizes"), "{e}");
    }
}
