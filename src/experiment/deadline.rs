//! `--deadline`: when a sweep stops, written as a duration from now (`2h30m`, `90m`, `45s`)
//! or a local time (`17:30`, the next such time; `2026-12-15T17:30`), read by jiff.

use std::time::{Duration, Instant, SystemTime};

use jiff::civil::{DateTime, Time};
use jiff::tz::TimeZone;
use jiff::{SignedDuration, Timestamp, ToSpan, ZonedDateTime};

/// When a sweep stops.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Deadline(pub SystemTime);

impl Deadline {
    /// The deadline on the monotonic clock (a deadline already past is now).
    pub fn instant(self) -> Instant {
        let left = self.0.duration_since(SystemTime::now()).unwrap_or_default();
        Instant::now() + left
    }
}

/// Parses `--deadline` (see the module docs); the error says what is allowed.
pub fn parse_deadline(text: &str) -> Result<Deadline, String> {
    let bad = || {
        format!(
            "--deadline {text}: expected a duration (2h30m, 90m, 45s) or a local time (17:30, 2026-12-15T17:30)"
        )
    };
    if !text.contains(':') {
        let d: SignedDuration = text.parse().map_err(|_| bad())?;
        let d = Duration::try_from(d).map_err(|_| bad())?;
        if d.is_zero() {
            return Err(bad());
        }
        return Ok(Deadline(SystemTime::now() + d));
    }
    let tz = TimeZone::system();
    let at: ZonedDateTime = if text.contains('T') {
        let dt: DateTime = text.parse().map_err(|_| bad())?;
        dt.to_zoned_datetime(tz).map_err(|_| bad())?
    } else {
        let t: Time = text.parse().map_err(|_| bad())?;
        let now = Timestamp::now().to_zoned_datetime(tz.clone());
        let today = now
            .date()
            .to_datetime(t)
            .to_zoned_datetime(tz.clone())
            .map_err(|_| bad())?;
        if today > now {
            today
        } else {
            let tomorrow = now.date().checked_add(1.day()).map_err(|_| bad())?;
            tomorrow
                .to_datetime(t)
                .to_zoned_datetime(tz)
                .map_err(|_| bad())?
        }
    };
    let at = SystemTime::try_from(at.timestamp()).map_err(|_| bad())?;
    Ok(Deadline(at))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn from_now(d: Deadline) -> f64 {
        match d.0.duration_since(SystemTime::now()) {
            Ok(left) => left.as_secs_f64(),
            Err(e) => -e.duration().as_secs_f64(),
        }
    }

    #[test]
    fn durations_count_from_now() {
        for (text, secs) in [
            ("2h30m", 9000.0),
            ("90m", 5400.0),
            ("45s", 45.0),
            ("1h", 3600.0),
        ] {
            let left = from_now(parse_deadline(text).unwrap());
            assert!((left - secs).abs() < 5.0, "{text}: {left} s from now");
        }
    }

    #[test]
    fn a_time_of_day_is_its_next_occurrence_and_a_date_time_is_itself() {
        let left = from_now(parse_deadline("17:30").unwrap());
        assert!(left > 0.0 && left <= 86_400.0 + 3_600.0, "{left}");
        let local = Timestamp::try_from(parse_deadline("17:30:15").unwrap().0)
            .unwrap()
            .to_zoned_datetime(TimeZone::system());
        assert_eq!((local.hour(), local.minute(), local.second()), (17, 30, 15));
        // A date in the past is kept as written (the runner stops at once).
        let past = parse_deadline("2026-01-02T03:04").unwrap();
        let local = Timestamp::try_from(past.0)
            .unwrap()
            .to_zoned_datetime(TimeZone::system());
        assert_eq!((local.year(), local.month(), local.day()), (2026, 1, 2));
        assert_eq!((local.hour(), local.minute()), (3, 4));
        assert!(from_now(past) < 0.0);
    }

    #[test]
    fn anything_else_is_refused_saying_what_is_allowed() {
        for text in [
            "soon",
            "0s",
            "-5m",
            "25:00",
            "2026-13-01T10:00",
            "10:61",
            "",
        ] {
            let e = parse_deadline(text).expect_err(text);
            assert!(e.contains("expected a duration"), "{text}: {e}");
        }
    }
}
