//! Episodes to the threshold as a time-to-event: Kaplan-Meier with the runs that never reach
//! it censored at their length, so that failures count (a mean over the runs that reached it
//! hides them).

/// One run's time to the event: the 1-based episode it reached the threshold, or None
/// (censored) after `length` episodes.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Time {
    /// Episode of the event, if it happened.
    pub event: Option<usize>,
    /// Episodes observed (the run's length).
    pub length: usize,
}

impl super::stats::Resampled for Time {
    fn feed(&self, hasher: &mut sha2::Sha256) {
        use sha2::Digest;
        hasher.update(self.event.map_or(0, |e| e as u64 + 1).to_le_bytes());
        hasher.update((self.length as u64).to_le_bytes());
    }
}

impl Time {
    fn at(&self) -> usize {
        self.event.unwrap_or(self.length)
    }
}

/// The Kaplan-Meier estimate of the share of runs that have *not yet* reached the threshold,
/// as steps `(episode, survival after it)` at each episode with an event.
pub fn kaplan_meier(times: &[Time]) -> Vec<(usize, f64)> {
    let mut order: Vec<&Time> = times.iter().collect();
    order.sort_by_key(|t| (t.at(), t.event.is_none()));
    let mut at_risk = order.len();
    let mut survival = 1.0;
    let mut steps = Vec::new();
    let mut i = 0;
    while i < order.len() {
        let e = order[i].at();
        let (mut events, mut leaving) = (0, 0);
        while i < order.len() && order[i].at() == e {
            events += usize::from(order[i].event.is_some());
            leaving += 1;
            i += 1;
        }
        if events > 0 {
            survival *= 1.0 - events as f64 / at_risk as f64;
            steps.push((e, survival));
        }
        at_risk -= leaving;
    }
    steps
}

/// The median time to the event: the first episode where the estimated survival reaches
/// 0.5 or below; None if it never does within the runs' observation.
pub fn km_median(times: &[Time]) -> Option<usize> {
    kaplan_meier(times)
        .into_iter()
        .find(|&(_, s)| s <= 0.5)
        .map(|(e, _)| e)
}

/// Share of runs that have reached the threshold by `episode` (1 - survival).
pub fn reached_by(steps: &[(usize, f64)], episode: usize) -> f64 {
    1.0 - steps
        .iter()
        .take_while(|(e, _)| *e <= episode)
        .last()
        .map_or(1.0, |&(_, s)| s)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn t(event: Option<usize>, length: usize) -> Time {
        Time { event, length }
    }

    #[test]
    fn kaplan_meier_matches_a_hand_computed_example_with_censoring() {
        // Six runs of 100 episodes: events at 10, 20, 20, 40; one censored at 30 (a shorter
        // run), one never (censored at 100).
        // At 10: 6 at risk, 1 event -> S = 5/6. At 20: 5 at risk, 2 events -> S = 5/6 * 3/5 = 1/2.
        // At 30 one leaves censored. At 40: 2 at risk, 1 event -> S = 1/2 * 1/2 = 1/4.
        let times = [
            t(Some(20), 100),
            t(Some(10), 100),
            t(None, 30),
            t(Some(40), 100),
            t(None, 100),
            t(Some(20), 100),
        ];
        let km = kaplan_meier(&times);
        let want = [(10, 5.0 / 6.0), (20, 0.5), (40, 0.25)];
        assert_eq!(km.len(), want.len());
        for ((e, s), (we, ws)) in km.iter().zip(want) {
            assert_eq!(*e, we);
            assert!((s - ws).abs() < 1e-12, "S({e}) = {s}, want {ws}");
        }
        assert_eq!(km_median(&times), Some(20));
        assert!((reached_by(&km, 39) - 0.5).abs() < 1e-12);
        assert!((reached_by(&km, 5) - 0.0).abs() < 1e-12);
        // An event and a censoring at the same episode: the event counts first.
        let tie = kaplan_meier(&[t(Some(5), 10), t(None, 5), t(Some(7), 10)]);
        assert_eq!((tie.len(), tie[0].0, tie[1]), (2, 5, (7, 0.0)));
        assert!((tie[0].1 - 2.0 / 3.0).abs() < 1e-12);
        // No run reaches it: no step, no median.
        assert_eq!(km_median(&[t(None, 50), t(None, 50)]), None);
    }
}
