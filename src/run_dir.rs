//! One new directory per run, named for its start time, for a service that
//! is restarted: each start writes its telemetry beside, never over, the
//! runs before it.
//!
//! Names are `run-YYYYMMDDTHHMMSSZ` (UTC, so they sort in start order and do
//! not jump with the local clock's offsets); a second start within the same
//! second gets `-2`, `-3`, … The directory is made with `create_dir`, which
//! fails on an existing one, so two processes never share a directory.

use std::io;
use std::path::{Path, PathBuf};
use std::time::{SystemTime, UNIX_EPOCH};

/// Makes a new directory for a run started at `now` under `parent` (which
/// must exist) and returns its path.
pub fn create_new(parent: &Path, now: SystemTime) -> io::Result<PathBuf> {
    let stem = format!("run-{}", utc_stamp(now));
    for n in 1..=1000u32 {
        let dir = if n == 1 { parent.join(&stem) } else { parent.join(format!("{stem}-{n}")) };
        match std::fs::create_dir(&dir) {
            Ok(()) => return Ok(dir),
            Err(e) if e.kind() == io::ErrorKind::AlreadyExists => {}
            Err(e) => return Err(e),
        }
    }
    Err(io::Error::new(io::ErrorKind::AlreadyExists, format!("1000 runs named {stem} already exist")))
}

/// `YYYYMMDDTHHMMSSZ` of `t` (UTC); times before 1970 read as 1970.
#[must_use]
pub fn utc_stamp(t: SystemTime) -> String {
    let secs = t.duration_since(UNIX_EPOCH).map_or(0, |d| d.as_secs());
    let (days, rest) = (secs / 86_400, secs % 86_400);
    let (y, m, d) = civil_from_days(days);
    format!("{y:04}{m:02}{d:02}T{:02}{:02}{:02}Z", rest / 3600, rest % 3600 / 60, rest % 60)
}

/// The proleptic Gregorian date `days` after 1970-01-01: count in 400-year
/// eras of 146 097 days, with years starting on 1 March so that the leap
/// day falls at the end of the year.
fn civil_from_days(days: u64) -> (u64, u64, u64) {
    let z = days + 719_468; // days since 0000-03-01
    let era = z / 146_097;
    let doe = z % 146_097; // day of the era, 0..146096
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365; // year of the era, 0..399
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100); // day of the March-based year
    let mp = (5 * doy + 2) / 153; // March = 0
    let day = doy - (153 * mp + 2) / 5 + 1;
    let month = if mp < 10 { mp + 3 } else { mp - 9 };
    let year = yoe + era * 400 + u64::from(month <= 2);
    (year, month, day)
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::time::Duration;

    fn at(secs: u64) -> SystemTime {
        UNIX_EPOCH + Duration::from_secs(secs)
    }

    #[test]
    fn stamps_are_utc_calendar_times() {
        assert_eq!(utc_stamp(at(0)), "19700101T000000Z");
        // `date -u -d @951782400`: the leap day of 2000, a year divisible by 400.
        assert_eq!(utc_stamp(at(951_782_400)), "20000229T000000Z");
        assert_eq!(utc_stamp(at(951_868_799)), "20000229T235959Z");
        assert_eq!(utc_stamp(at(951_868_800)), "20000301T000000Z");
        // 2100 is no leap year: 28 February is followed by 1 March.
        assert_eq!(utc_stamp(at(4_107_542_400)), "21000301T000000Z");
        assert_eq!(utc_stamp(at(4_107_542_399)), "21000228T235959Z");
        assert_eq!(utc_stamp(at(1_781_000_000)), "20260609T101320Z");
    }

    #[test]
    fn each_run_gets_a_new_directory() {
        let parent = tempfile::tempdir().unwrap();
        let t = at(1_781_000_000);
        let a = create_new(parent.path(), t).unwrap();
        std::fs::write(a.join("telemetry.csv"), "first run").unwrap();
        let b = create_new(parent.path(), t).unwrap();
        let c = create_new(parent.path(), t + Duration::from_secs(1)).unwrap();
        assert_eq!(a.file_name().unwrap(), "run-20260609T101320Z");
        assert_eq!(b.file_name().unwrap(), "run-20260609T101320Z-2");
        assert_eq!(c.file_name().unwrap(), "run-20260609T101321Z");
        assert_eq!(std::fs::read_to_string(a.join("telemetry.csv")).unwrap(), "first run");
        assert!(create_new(&parent.path().join("missing"), t).is_err());
    }
}
