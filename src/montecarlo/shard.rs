//! A campaign cut into shards, their files, and the merge.
//!
//! Shard K of N (0-based) runs the members `K·R/N .. (K+1)·R/N` of a
//! campaign of R runs. Each shard writes one JSON-lines file:
//!
//! ```text
//! {"start":{"campaign":{"runs":R,"seed":S,"turbulence":"light","sigma_mps":1.56},"shard":K,"of":N,"first_run":a,"end_run":b}}
//! {"run":{"run":a,"run_seed":…,"docked":true,"miss_m":0.12,…}}
//! …
//! {"end":{"rows":b-a,"wall_time_s":12.3}}
//! ```
//!
//! The `end` line is written last, after every row, so a shard that was
//! killed (or whose machine died) has none and the merge calls it
//! incomplete instead of summarising a part of the campaign. A shard whose
//! file is missing (it never started, or its config was refused) is named
//! by its number.

use std::fs::File;
use std::io::{BufRead, BufReader, BufWriter, Write};
use std::ops::Range;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use super::{Campaign, RunRow, Summary, summarise};

/// Shard `index` of `count`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Shard {
    pub index: usize,
    pub count: usize,
}

impl Shard {
    /// The whole campaign as one shard.
    pub const WHOLE: Shard = Shard { index: 0, count: 1 };

    /// Parses `K/N` with 0 ≤ K < N.
    pub fn parse(s: &str) -> Result<Self, String> {
        let (k, n) = s.split_once('/').ok_or_else(|| format!("{s:?}: expected K/N, e.g. 0/4"))?;
        let index: usize = k.trim().parse().map_err(|_| format!("{s:?}: K is not a number"))?;
        let count: usize = n.trim().parse().map_err(|_| format!("{s:?}: N is not a number"))?;
        if count == 0 || index >= count {
            return Err(format!("{s:?}: need 0 <= K < N"));
        }
        Ok(Self { index, count })
    }

    /// The members of a campaign of `runs` this shard runs.
    #[must_use]
    pub fn range(self, runs: usize) -> Range<usize> {
        (self.index * runs / self.count)..((self.index + 1) * runs / self.count)
    }
}

impl std::fmt::Display for Shard {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}/{}", self.index, self.count)
    }
}

/// The first line of a shard file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ShardStart {
    pub campaign: Campaign,
    pub shard: usize,
    pub of: usize,
    pub first_run: usize,
    pub end_run: usize,
}

/// The last line of a complete shard file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ShardEnd {
    pub rows: usize,
    pub wall_time_s: f64,
}

/// One line of a shard file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ShardLine {
    Start(ShardStart),
    Run(RunRow),
    End(ShardEnd),
}

/// Why shard files do not merge into a campaign. All are bad input (the
/// files given), and each names the file or the shard.
#[derive(Debug, thiserror::Error)]
pub enum MergeError {
    #[error("no shard files given")]
    NoFiles,
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("{path}: line {line}: {message}")]
    Parse { path: PathBuf, line: usize, message: String },
    #[error(
        "{path}: shard {shard}/{of} is incomplete: {rows} of {expected} runs and no end line (was it killed?)"
    )]
    Incomplete { path: PathBuf, shard: usize, of: usize, rows: usize, expected: usize },
    #[error("{path}: its campaign ({theirs}) is not the first file's ({ours})")]
    OtherCampaign { path: PathBuf, theirs: String, ours: String },
    #[error("{path} and {other}: both hold shard {shard}/{of}")]
    Duplicate { path: PathBuf, other: PathBuf, shard: usize, of: usize },
    /// Shards no file holds, with the runs each would have run.
    #[error("missing shard(s), no file holds them: {}", list_missing(missing, *of))]
    Missing { missing: Vec<(usize, Range<usize>)>, of: usize },
    #[error(
        "{path}: rows do not match its start line (run {run} outside {first_run}..{end_run}, or rows out of order)"
    )]
    Rows { path: PathBuf, run: usize, first_run: usize, end_run: usize },
}

/// Writes a shard file.
pub fn write(
    path: &Path,
    campaign: &Campaign,
    shard: Shard,
    rows: &[RunRow],
    wall_time_s: f64,
) -> std::io::Result<()> {
    let range = shard.range(campaign.runs);
    let mut w = BufWriter::new(File::create(path)?);
    let mut line = |l: &ShardLine| -> std::io::Result<()> {
        serde_json::to_writer(&mut w, l)?;
        w.write_all(b"\n")
    };
    line(&ShardLine::Start(ShardStart {
        campaign: campaign.clone(),
        shard: shard.index,
        of: shard.count,
        first_run: range.start,
        end_run: range.end,
    }))?;
    for r in rows {
        line(&ShardLine::Run(r.clone()))?;
    }
    line(&ShardLine::End(ShardEnd { rows: rows.len(), wall_time_s }))?;
    w.into_inner().map_err(std::io::IntoInnerError::into_error)?.sync_all()
}

/// A shard file read back whole.
#[derive(Debug, Clone, PartialEq)]
pub struct ShardFile {
    pub path: PathBuf,
    pub start: ShardStart,
    pub rows: Vec<RunRow>,
    pub end: ShardEnd,
}

/// Reads a shard file; an incomplete one is an error naming the shard.
pub fn read(path: &Path) -> Result<ShardFile, MergeError> {
    let io = |source| MergeError::Io { path: path.to_owned(), source };
    let parse = |line: usize, message: String| MergeError::Parse { path: path.to_owned(), line, message };
    let reader = BufReader::new(File::open(path).map_err(io)?);
    let mut start: Option<ShardStart> = None;
    let mut rows = Vec::new();
    let mut end = None;
    for (i, text) in reader.lines().enumerate() {
        let text = text.map_err(io)?;
        if text.trim().is_empty() {
            continue;
        }
        if end.is_some() {
            return Err(parse(i + 1, "a line after the end line".into()));
        }
        // A line cut off by a kill is not JSON: the shard is incomplete.
        let Ok(line) = serde_json::from_str::<ShardLine>(&text) else {
            if start.is_some() {
                break;
            }
            return Err(parse(
                i + 1,
                "not a shard start line (is this an aar-hil montecarlo --jsonl file?)".into(),
            ));
        };
        match (line, &start) {
            (ShardLine::Start(s), None) => start = Some(s),
            (ShardLine::Start(_), Some(_)) => return Err(parse(i + 1, "a second start line".into())),
            (_, None) => return Err(parse(i + 1, "the first line must be the start line".into())),
            (ShardLine::Run(r), Some(_)) => rows.push(r),
            (ShardLine::End(e), Some(_)) => end = Some(e),
        }
    }
    let start = start.ok_or_else(|| parse(1, "empty file".into()))?;
    let expected = start.end_run.saturating_sub(start.first_run);
    match end {
        Some(end) if end.rows == rows.len() && rows.len() == expected => {
            for (k, r) in rows.iter().enumerate() {
                if r.run != start.first_run + k {
                    return Err(MergeError::Rows {
                        path: path.to_owned(),
                        run: r.run,
                        first_run: start.first_run,
                        end_run: start.end_run,
                    });
                }
            }
            Ok(ShardFile { path: path.to_owned(), start, rows, end })
        }
        _ => Err(MergeError::Incomplete {
            path: path.to_owned(),
            shard: start.shard,
            of: start.of,
            rows: rows.len(),
            expected,
        }),
    }
}

/// Merges the shard files of one campaign into its summary, the one a
/// single machine would compute from the same runs (its `wall_time_s` is
/// the sum of the shards').
pub fn merge(paths: &[PathBuf]) -> Result<Summary, MergeError> {
    let first_path = paths.first().ok_or(MergeError::NoFiles)?;
    let files = paths.iter().map(|p| read(p)).collect::<Result<Vec<_>, _>>()?;
    let first = &files[0];
    let (campaign, of) = (&first.start.campaign, first.start.of);
    let mut by_shard: Vec<Option<&ShardFile>> = vec![None; of];
    for f in &files {
        if f.start.campaign != *campaign || f.start.of != of {
            return Err(MergeError::OtherCampaign {
                path: f.path.clone(),
                theirs: describe(&f.start),
                ours: format!("{} ({})", describe(&first.start), first_path.display()),
            });
        }
        let slot = by_shard.get_mut(f.start.shard).ok_or_else(|| MergeError::Parse {
            path: f.path.clone(),
            line: 1,
            message: format!("shard {} of {of} does not exist", f.start.shard),
        })?;
        if let Some(other) = slot {
            return Err(MergeError::Duplicate {
                path: f.path.clone(),
                other: other.path.clone(),
                shard: f.start.shard,
                of,
            });
        }
        let expected = Shard { index: f.start.shard, count: of }.range(campaign.runs);
        if (f.start.first_run..f.start.end_run) != expected {
            return Err(MergeError::Rows {
                path: f.path.clone(),
                run: f.start.first_run,
                first_run: expected.start,
                end_run: expected.end,
            });
        }
        *slot = Some(f);
    }
    let missing: Vec<(usize, Range<usize>)> = (0..of)
        .filter(|&k| by_shard[k].is_none())
        .map(|k| (k, Shard { index: k, count: of }.range(campaign.runs)))
        .collect();
    if !missing.is_empty() {
        return Err(MergeError::Missing { missing, of });
    }
    let rows: Vec<RunRow> = by_shard.iter().flatten().flat_map(|f| f.rows.iter().cloned()).collect();
    let wall_time_s = files.iter().map(|f| f.end.wall_time_s).sum();
    Ok(summarise(&rows, campaign, wall_time_s))
}

fn list_missing(missing: &[(usize, Range<usize>)], of: usize) -> String {
    let each: Vec<String> =
        missing.iter().map(|(k, r)| format!("{k}/{of} (runs {}..{})", r.start, r.end)).collect();
    each.join(", ")
}

fn describe(s: &ShardStart) -> String {
    let c = &s.campaign;
    format!("{} runs, seed {}, {} turbulence, {} shards", c.runs, c.seed, c.turbulence, s.of)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shards_cover_the_campaign_once() {
        for runs in [0usize, 1, 7, 1000] {
            for count in 1..=9 {
                let mut next = 0;
                for index in 0..count {
                    let r = Shard { index, count }.range(runs);
                    assert_eq!(r.start, next, "{runs} runs, {index}/{count}");
                    next = r.end;
                }
                assert_eq!(next, runs);
            }
        }
        assert_eq!(Shard::parse("2/5").unwrap(), Shard { index: 2, count: 5 });
        for bad in ["5/5", "1", "a/2", "0/0", "-1/3"] {
            assert!(Shard::parse(bad).is_err(), "{bad}");
        }
    }

    #[test]
    fn a_shard_file_gives_back_the_very_numbers_written() {
        // Light turbulence's σ at the shipped altitude, and a sum that is not
        // the decimal it prints as: without serde_json's exact float parser
        // both come back one unit in the last place off, and a merged
        // summary would differ from the single-machine one.
        let campaign = Campaign {
            runs: 1,
            seed: 0,
            turbulence: "light".into(),
            sigma_mps: 1.562_239_999_999_999_9,
            vision: "pipeline".into(),
        };
        let row: RunRow = serde_json::from_str(
            r#"{"run":0,"run_seed":1,"offset_x_m":0.1,"offset_y_m":0.2,"offset_z_m":0.3,"docked":true,
            "final_state":"contact","miss_m":0.1,"closure_mps":null,"contact_time_s":16.219999999999736,
            "sim_time_s":19.2,"attempts":1,"frames":3,"frames_dropped":0,"reason":"","frames_tracked":3,
            "first_lock_frame":0,"worst_error_m":0.2}"#,
        )
        .unwrap();
        let row = RunRow { miss_m: 0.1 + 0.2, ..row };
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("s.jsonl");
        write(&path, &campaign, Shard::WHOLE, std::slice::from_ref(&row), 1.0).unwrap();
        let back = read(&path).unwrap();
        assert_eq!(back.start.campaign.sigma_mps.to_bits(), campaign.sigma_mps.to_bits());
        assert_eq!(back.rows, [row], "an old shard file's row (no appearance) reads as None too");
    }
}
