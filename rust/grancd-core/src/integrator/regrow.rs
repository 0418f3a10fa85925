//! The backoff policy of step regrowth (`SolverParams::dt_regrow = Backoff`): every interval of
//! dt is covered exactly, as with `dt_regrow_after = 0`, but an interval is first tried at a
//! start size that halves after each interval that needed a cut and doubles back after enough
//! clean intervals. How many is learnt: each failed doubling (the next interval, tried at the
//! doubled size, was cut again) doubles the wait, each one that held halves it. While cuts are
//! rare a cut interval is followed by the full step at once (the wait stays 0, which is
//! `dt_regrow_after = 0`). Where the full step trips the guard in almost every interval, the
//! wait grows to its cap and the packing runs at the size it can take instead of throwing a
//! full-step solve away in every interval.

/// The learnt state of the policy (checkpointed with the clock).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Backoff {
    /// Clean intervals required before the start size doubles.
    pub wait: u64,
    /// The last interval was the first one at a just-doubled start size.
    pub growing: bool,
}

impl Backoff {
    /// After an interval that was first tried at `start` (a dyadic fraction of `dt`) and
    /// needed a cut or not: the start size of the next interval. `calm` counts the clean
    /// intervals since the last cut or doubling; the wait never exceeds `cap`.
    pub fn next_start(
        &mut self,
        cut: bool,
        start: f64,
        calm: &mut u64,
        (dt, h_min, cap): (f64, f64, u64),
    ) -> f64 {
        let mut next = start;
        if cut {
            if self.growing {
                self.wait = (2 * self.wait).max(1).min(cap);
            }
            next = (0.5 * start).max(h_min);
            *calm = 0;
        } else {
            if self.growing {
                self.wait /= 2;
            }
            *calm += 1;
        }
        self.growing = false;
        if next < dt && *calm >= self.wait {
            next = (2.0 * next).min(dt);
            *calm = 0;
            self.growing = true;
        }
        next
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const DT: f64 = 1.0;
    const LIMITS: (f64, f64, u64) = (DT, 1.0 / 16.0, 20);

    /// Start sizes of a sequence of intervals, `true` = the interval needed a cut.
    fn starts(cuts: &[bool]) -> (Vec<f64>, Backoff) {
        let (mut b, mut calm, mut start) = (Backoff::default(), 0, DT);
        let mut out = Vec::new();
        for &cut in cuts {
            start = b.next_start(cut, start, &mut calm, LIMITS);
            out.push(start);
        }
        (out, b)
    }

    #[test]
    fn a_rare_cut_is_followed_by_the_full_step() {
        // dt_regrow_after = 0: the interval after a cut one starts at dt again
        let (s, b) = starts(&[false, true, false, false, true, false]);
        assert_eq!(s, vec![DT; 6]);
        assert_eq!(b.wait, 0);
    }

    #[test]
    fn a_cut_after_every_doubling_backs_off_to_the_cap() {
        // the full step fails in every interval, its half never does
        let (mut b, mut calm, mut start) = (Backoff::default(), 0, DT);
        let mut full_tries = 0;
        for _ in 0..400 {
            let cut = start == DT;
            full_tries += cut as u32;
            start = b.next_start(cut, start, &mut calm, LIMITS);
            assert!(start == DT || start == 0.5 * DT, "{start}");
        }
        assert_eq!(b.wait, 20);
        // waits 1, 2, 4, 8, 16, then 20: about 400 / 21 + 6 full-step tries, not 200
        assert!((20..=30).contains(&full_tries), "{full_tries}");
    }

    #[test]
    fn a_doubling_that_holds_halves_the_wait() {
        let (mut b, mut calm) = (
            Backoff {
                wait: 8,
                growing: false,
            },
            0,
        );
        let mut start = b.next_start(true, DT, &mut calm, LIMITS);
        assert_eq!(start, 0.5 * DT);
        for _ in 0..8 {
            start = b.next_start(false, start, &mut calm, LIMITS);
        }
        assert_eq!((start, b.growing), (DT, true));
        start = b.next_start(false, start, &mut calm, LIMITS);
        assert_eq!((start, b.wait, b.growing), (DT, 4, false));
    }

    #[test]
    fn the_start_size_stays_within_h_min_and_dt() {
        let (s, _) = starts(&[true; 12]);
        assert!(s.iter().all(|&h| (1.0 / 16.0..=DT).contains(&h)), "{s:?}");
        // a cap of 0 is dt_regrow_after = 0 whatever happens
        let (mut b, mut calm, mut start) = (Backoff::default(), 0, DT);
        for k in 0..50 {
            start = b.next_start(k % 2 == 0, start, &mut calm, (DT, 1.0 / 16.0, 0));
            assert_eq!((start, b.wait), (DT, 0));
        }
    }
}
