//! The hand-trajectory format of `data/README.md` and its validating loader.
//!
//! Two CSV files: `NAME.csv` with one row per tracker sample (`trial,t,x,y,z`) and
//! `NAME.trials.csv` with one row per trial (`trial,goal_x,goal_y,goal_z,
//! obstacle_x,obstacle_y,obstacle_z`). Metres and seconds, the tracking frame of
//! section IV-A. A file that cannot be read as this format is an error; a trial
//! whose data are unusable is skipped with its reason in `TrialSet::skipped`.

use super::DemoError;
use crate::rl::task::Scene;
use crate::util::excerpt::quoted;
use serde::{Deserialize, Serialize};
use std::collections::HashMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

pub const TRAJECTORY_HEADER: [&str; 5] = ["trial", "t", "x", "y", "z"];
pub const TABLE_HEADER: [&str; 7] = [
    "trial",
    "goal_x",
    "goal_y",
    "goal_z",
    "obstacle_x",
    "obstacle_y",
    "obstacle_z",
];
/// The comment line of `NAME.csv` that links it to its table: the FNV-1a 64 of
/// the table's rows (see [`table_checksum`]), checked on loading.
pub const TABLE_LINK: &str = "table-fnv1a:";
/// A trial needs at least this many samples (0.1 s at 100 Hz).
pub const MIN_SAMPLES: usize = 10;
/// The hand must travel at least this far (m) for a speed to be normalised.
pub const MIN_PATH_LENGTH: f64 = 0.01;
/// The goal must be at least this far (m) from the start: the DMP's forcing gain.
pub const MIN_GOAL_DISTANCE: f64 = 0.01;
/// Coordinates beyond this (m) are taken as a unit error (millimetres, say).
pub const MAX_COORDINATE: f64 = 10.0;

/// One recorded reaching motion: tracker samples of the wrist, the goal marker and
/// the obstacle (centre of the cylinder's top).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Trial {
    pub id: u32,
    pub goal: [f64; 3],
    pub obstacle: [f64; 3],
    /// Sample times (s), strictly increasing.
    pub t: Vec<f64>,
    /// Wrist positions (m), one per sample.
    pub x: Vec<[f64; 3]>,
}

impl Trial {
    /// The hand's first sample, which is the DMP's x_0 (section IV-C).
    pub fn start(&self) -> [f64; 3] {
        self.x.first().copied().unwrap_or([0.0; 3])
    }

    /// The DMP scene of this trial: start x_0^H, goal x_g^H, obstacle x_b.
    pub fn scene(&self) -> Scene {
        Scene {
            start: self.start(),
            goal: self.goal,
            obstacle: self.obstacle,
        }
    }

    /// Checks everything the normalisation and the translation rely on; the error
    /// is the reason the trial is skipped.
    pub fn validate(&self) -> Result<(), String> {
        if self.t.len() != self.x.len() {
            return Err(format!(
                "{} times but {} positions",
                self.t.len(),
                self.x.len()
            ));
        }
        if self.t.len() < MIN_SAMPLES {
            return Err(format!(
                "{} samples, expected at least {MIN_SAMPLES}",
                self.t.len()
            ));
        }
        for (what, v) in [("goal", &self.goal), ("obstacle", &self.obstacle)] {
            check_point(what, v)?;
        }
        for (i, (t, x)) in self.t.iter().zip(&self.x).enumerate() {
            if !t.is_finite() {
                return Err(format!("sample {i}: t = {t}, expected a finite time"));
            }
            check_point(&format!("sample {i}"), x)?;
            if i > 0 && *t <= self.t[i - 1] {
                return Err(format!(
                    "sample {i}: t = {t} s is not after the previous sample's {} s",
                    self.t[i - 1]
                ));
            }
        }
        let length = path_length(&self.x);
        if length < MIN_PATH_LENGTH {
            return Err(format!(
                "path length {length:.4} m, expected at least {MIN_PATH_LENGTH} m (the hand did not move)"
            ));
        }
        let span = distance(&self.goal, &self.start());
        if span < MIN_GOAL_DISTANCE {
            return Err(format!(
                "goal {span:.4} m from the start, expected at least {MIN_GOAL_DISTANCE} m"
            ));
        }
        Ok(())
    }
}

fn check_point(what: &str, v: &[f64; 3]) -> Result<(), String> {
    for (axis, c) in ["x", "y", "z"].iter().zip(v) {
        if !c.is_finite() {
            return Err(format!("{what} {axis} = {c}, expected a finite number"));
        }
        if c.abs() > MAX_COORDINATE {
            return Err(format!(
                "{what} {axis} = {c}, expected metres (|{axis}| <= {MAX_COORDINATE})"
            ));
        }
    }
    Ok(())
}

pub(crate) fn distance(a: &[f64; 3], b: &[f64; 3]) -> f64 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
}

/// L = sum ||x_i - x_{i-1}|| (section IV-B).
pub fn path_length(x: &[[f64; 3]]) -> f64 {
    x.windows(2).map(|w| distance(&w[1], &w[0])).sum()
}

/// A trial left out of a set, and why.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct SkippedTrial {
    pub trial: u32,
    pub reason: String,
}

/// The valid trials of a source, the skipped ones with their reasons, and whether
/// the source is synthetic (it must then be labelled so wherever it is shown).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TrialSet {
    /// Where the set came from (a path, or the shipped set's name).
    pub source: String,
    /// Marked by a `# synthetic` comment line in the trajectory file.
    pub synthetic: bool,
    /// The file's `#` comment lines, without the `#`.
    pub comments: Vec<String>,
    pub trials: Vec<Trial>,
    pub skipped: Vec<SkippedTrial>,
}

impl TrialSet {
    /// "synthetic" or "recorded", for reports.
    pub fn kind(&self) -> &'static str {
        if self.synthetic {
            "synthetic"
        } else {
            "recorded"
        }
    }

    /// A one-line label for reports: the source and, loudly, whether it is synthetic.
    pub fn label(&self) -> String {
        if self.synthetic {
            format!(
                "{} (SYNTHETIC hand trajectories, not human recordings)",
                self.source
            )
        } else {
            self.source.clone()
        }
    }

    /// An error when no trial is usable.
    pub fn require_trials(&self) -> Result<(), DemoError> {
        if self.trials.is_empty() {
            Err(DemoError::NoTrials {
                source_name: self.source.clone(),
                skipped: self.skipped.len(),
                first: self
                    .skipped
                    .first()
                    .map(|s| format!("; trial {}: {}", s.trial, s.reason))
                    .unwrap_or_default(),
            })
        } else {
            Ok(())
        }
    }
}

/// `NAME.csv` -> `NAME.trials.csv` (any other name gets `.trials.csv` appended).
pub fn trial_table_path(trajectories: &Path) -> PathBuf {
    let s = trajectories.as_os_str().to_string_lossy();
    match s.strip_suffix(".csv") {
        Some(stem) => PathBuf::from(format!("{stem}.trials.csv")),
        None => PathBuf::from(format!("{s}.trials.csv")),
    }
}

/// Loads `NAME.csv` and the per-trial table `NAME.trials.csv` beside it.
pub fn load_trials(trajectories: &Path) -> Result<TrialSet, DemoError> {
    load_trials_with_table(trajectories, &trial_table_path(trajectories))
}

pub fn load_trials_with_table(trajectories: &Path, table: &Path) -> Result<TrialSet, DemoError> {
    let traj_name = trajectories.display().to_string();
    let table_name = table.display().to_string();
    let traj = read_text(trajectories)?;
    let tab = read_text(table).map_err(|e| match e {
        DemoError::Read { path, error } => DemoError::Read {
            path: format!("{path} (the per-trial table of {traj_name})"),
            error,
        },
        other => other,
    })?;
    parse_trials(&traj, &traj_name, &tab, &table_name)
}

fn read_text(path: &Path) -> Result<String, DemoError> {
    let shown = path.display().to_string();
    let bytes = crate::util::fsutil::read_capped(path, crate::util::fsutil::MAX_CSV_BYTES)
        .map_err(|error| DemoError::Read {
            path: shown.clone(),
            error,
        })?;
    String::from_utf8(bytes).map_err(|e| DemoError::NotText {
        path: shown,
        offset: e.utf8_error().valid_up_to(),
    })
}

/// A per-trial table row: goal marker, obstacle top.
type GoalAndObstacle = ([f64; 3], [f64; 3]);

/// One trial while its rows are being gathered.
struct Gathering {
    id: u32,
    t: Vec<f64>,
    x: Vec<[f64; 3]>,
    problem: Option<String>,
}

/// Parses the two files of the format (see the module docs).
pub fn parse_trials<'a>(
    trajectories: &'a str,
    traj_name: &str,
    table: &'a str,
    table_name: &str,
) -> Result<TrialSet, DemoError> {
    // A UTF-8 BOM (as some spreadsheets write) is not part of the header.
    let bom = |text: &'a str| text.strip_prefix('\u{feff}').unwrap_or(text);
    let (trajectories, table) = (bom(trajectories), bom(table));
    let mut comments = Vec::new();
    let (order, index) = gather_samples(trajectories, traj_name, &mut comments)?;
    check_link(&mut comments, traj_name, table, table_name)?;
    if order.is_empty() {
        return Err(DemoError::File {
            path: traj_name.to_string(),
            message: "no samples, expected rows of trial,t,x,y,z".to_string(),
        });
    }
    let (scenes, table_only) = read_scenes(table, table_name, &index)?;

    let mut set = TrialSet {
        source: traj_name.to_string(),
        synthetic: comments
            .iter()
            .any(|c| c.trim_start().to_ascii_lowercase().starts_with("synthetic")),
        comments,
        trials: Vec::new(),
        skipped: Vec::new(),
    };
    for g in order {
        let scene = scenes.get(&g.id).cloned().unwrap_or_else(|| {
            Err(format!(
                "no goal and obstacle: trial {} is missing from {table_name}",
                g.id
            ))
        });
        let id = g.id;
        match assemble(g, scene) {
            Ok(trial) => set.trials.push(trial),
            Err(reason) => set.skipped.push(SkippedTrial { trial: id, reason }),
        }
    }
    for id in table_only {
        set.skipped.push(SkippedTrial {
            trial: id,
            reason: format!("listed in {table_name} but has no samples in {traj_name}"),
        });
    }
    Ok(set)
}

/// The trajectories file's samples gathered per trial, in the order trials
/// first appear, with each trial's place in that order; the file's comments
/// go to `comments`. A trial's first bad sample is its `problem`.
fn gather_samples(
    trajectories: &str,
    traj_name: &str,
    comments: &mut Vec<String>,
) -> Result<(Vec<Gathering>, HashMap<u32, usize>), DemoError> {
    let mut order: Vec<Gathering> = Vec::new();
    let mut index: HashMap<u32, usize> = HashMap::new();
    for (line, fields) in rows(trajectories, traj_name, &TRAJECTORY_HEADER, Some(comments))? {
        let id = trial_id(fields[0], traj_name, line)?;
        let mut v = [0.0; 4];
        for (k, f) in fields[1..].iter().enumerate() {
            v[k] = number(f, TRAJECTORY_HEADER[k + 1], traj_name, line)?;
        }
        let slot = *index.entry(id).or_insert_with(|| {
            order.push(Gathering {
                id,
                t: Vec::new(),
                x: Vec::new(),
                problem: None,
            });
            order.len() - 1
        });
        let g = &mut order[slot];
        if g.problem.is_none() {
            if let Some(k) = v.iter().position(|c| !c.is_finite()) {
                g.problem = Some(format!(
                    "line {line}: {} = {}, expected a finite number",
                    TRAJECTORY_HEADER[k + 1],
                    v[k]
                ));
            } else if let Some(&prev) = g.t.last() {
                if v[0] <= prev {
                    g.problem = Some(format!(
                        "line {line}: t = {} s is not after the previous sample's {prev} s (time must increase)",
                        v[0]
                    ));
                }
            }
        }
        g.t.push(v[0]);
        g.x.push([v[1], v[2], v[3]]);
    }
    Ok((order, index))
}

/// Each trial's goal and obstacle from the per-trial table, or why they are unusable.
type Scenes = HashMap<u32, Result<GoalAndObstacle, String>>;

/// The per-trial table's scenes, and its trials that have no samples (not in
/// `index`), in table order.
fn read_scenes(
    table: &str,
    table_name: &str,
    index: &HashMap<u32, usize>,
) -> Result<(Scenes, Vec<u32>), DemoError> {
    let mut scenes: Scenes = HashMap::new();
    let mut table_lines: HashMap<u32, usize> = HashMap::new();
    let mut table_only = Vec::new();
    for (line, fields) in rows(table, table_name, &TABLE_HEADER, None)? {
        let id = trial_id(fields[0], table_name, line)?;
        let mut v = [0.0; 6];
        for (k, f) in fields[1..].iter().enumerate() {
            v[k] = number(f, TABLE_HEADER[k + 1], table_name, line)?;
        }
        let entry = if let Some(first) = table_lines.get(&id) {
            Err(format!(
                "listed twice in {table_name} (lines {first} and {line})"
            ))
        } else if let Some(k) = v.iter().position(|c| !c.is_finite()) {
            Err(format!(
                "{table_name} line {line}: {} = {}, expected a finite number",
                TABLE_HEADER[k + 1],
                v[k]
            ))
        } else {
            Ok(([v[0], v[1], v[2]], [v[3], v[4], v[5]]))
        };
        table_lines.entry(id).or_insert(line);
        if !index.contains_key(&id) && !scenes.contains_key(&id) {
            table_only.push(id);
        }
        scenes.insert(id, entry);
    }
    Ok((scenes, table_only))
}

/// The gathered trial with its scene, validated, or why it is skipped.
fn assemble(g: Gathering, scene: Result<GoalAndObstacle, String>) -> Result<Trial, String> {
    match (g.problem, scene) {
        (Some(p), _) => Err(p),
        (None, Err(e)) => Err(e),
        (None, Ok((goal, obstacle))) => {
            let trial = Trial {
                id: g.id,
                goal,
                obstacle,
                t: g.t,
                x: g.x,
            };
            trial.validate().map(|()| trial)
        }
    }
}

/// The checksum that links a table to its trajectories: FNV-1a 64 over the
/// table's rows (blank lines, `#` comments and surrounding spaces left out, each
/// row ended by `\n`), so line endings and comments do not break the link.
pub fn table_checksum(table: &str) -> u64 {
    let mut rows = String::with_capacity(table.len());
    for line in table.lines() {
        let line = line.trim();
        if !line.is_empty() && !line.starts_with('#') {
            rows.push_str(line);
            rows.push('\n');
        }
    }
    crate::util::checksum::fnv1a(rows.as_bytes())
}

/// Takes the link line out of the comments and, when there is one, checks that the
/// table is the one the trajectories were written with.
fn check_link(
    comments: &mut Vec<String>,
    traj_name: &str,
    table: &str,
    table_name: &str,
) -> Result<(), DemoError> {
    let mut links = Vec::new();
    comments.retain(|c| match c.strip_prefix(TABLE_LINK) {
        Some(value) => {
            links.push(value.trim().to_string());
            false
        }
        None => true,
    });
    for link in links {
        let expected = u64::from_str_radix(&link, 16)
            .ok()
            .filter(|_| link.len() == 16)
            .ok_or_else(|| DemoError::File {
                path: traj_name.to_string(),
                message: format!(
                    "the comment \"# {TABLE_LINK}\" holds {}, expected 16 hex digits",
                    quoted(&link)
                ),
            })?;
        let found = table_checksum(table);
        if found != expected {
            return Err(DemoError::NotAPair {
                trajectories: traj_name.to_string(),
                table: table_name.to_string(),
                expected,
                found,
            });
        }
    }
    Ok(())
}

/// The data rows of a CSV with a required header: `(line, fields)`. Blank lines
/// are skipped; `#` lines are comments (collected when asked for).
fn rows<'a>(
    text: &'a str,
    name: &str,
    header: &[&str],
    mut comments: Option<&mut Vec<String>>,
) -> Result<Vec<(usize, Vec<&'a str>)>, DemoError> {
    let line_err = |line: usize, message: String| DemoError::Line {
        path: name.to_string(),
        line,
        message,
    };
    let mut out = Vec::new();
    let mut seen_header = false;
    let expected = header.join(",");
    for (i, raw) in text.lines().enumerate() {
        let line = i + 1;
        let raw = raw.trim();
        if raw.is_empty() {
            continue;
        }
        if let Some(c) = raw.strip_prefix('#') {
            if let Some(list) = comments.as_deref_mut() {
                list.push(c.trim().to_string());
            }
            continue;
        }
        let fields: Vec<&str> = raw.split(',').map(str::trim).collect();
        if !seen_header {
            let matches = fields.len() == header.len()
                && fields
                    .iter()
                    .zip(header)
                    .all(|(f, h)| f.eq_ignore_ascii_case(h));
            if !matches {
                return Err(line_err(
                    line,
                    format!("header is {}, expected \"{expected}\"", quoted(raw)),
                ));
            }
            seen_header = true;
            continue;
        }
        if fields.len() != header.len() {
            return Err(line_err(
                line,
                format!(
                    "{} fields, expected {} ({expected})",
                    fields.len(),
                    header.len()
                ),
            ));
        }
        out.push((line, fields));
    }
    if !seen_header {
        return Err(DemoError::File {
            path: name.to_string(),
            message: format!("empty, expected a header \"{expected}\" and rows"),
        });
    }
    Ok(out)
}

fn trial_id(field: &str, name: &str, line: usize) -> Result<u32, DemoError> {
    field.parse::<u32>().map_err(|_| DemoError::Line {
        path: name.to_string(),
        line,
        message: format!(
            "trial is {}, expected a non-negative integer",
            quoted(field)
        ),
    })
}

/// A number, or an error for junk; NaN and infinities parse and are judged per trial.
fn number(field: &str, column: &str, name: &str, line: usize) -> Result<f64, DemoError> {
    field.parse::<f64>().map_err(|_| DemoError::Line {
        path: name.to_string(),
        line,
        message: format!("{column} is {}, expected a number", quoted(field)),
    })
}

/// The two files' text for a set (trajectories, per-trial table). Comments first;
/// a synthetic set always carries its `# synthetic` line.
pub fn format_trials(set: &TrialSet) -> (String, String) {
    let mut traj = String::with_capacity(set.trials.iter().map(|t| t.t.len() * 40).sum());
    let mut has_marker = false;
    for c in &set.comments {
        has_marker |= c.trim_start().to_ascii_lowercase().starts_with("synthetic");
        let _ = writeln!(traj, "# {c}");
    }
    if set.synthetic && !has_marker {
        let _ = writeln!(traj, "# synthetic: not human recordings");
    }
    let mut table = String::new();
    let _ = writeln!(table, "{}", TABLE_HEADER.join(","));
    for trial in &set.trials {
        let (g, b) = (trial.goal, trial.obstacle);
        let _ = writeln!(
            table,
            "{},{},{},{},{},{},{}",
            trial.id, g[0], g[1], g[2], b[0], b[1], b[2]
        );
    }
    let _ = writeln!(traj, "# {TABLE_LINK} {:016x}", table_checksum(&table));
    let _ = writeln!(traj, "{}", TRAJECTORY_HEADER.join(","));
    for trial in &set.trials {
        for (t, x) in trial.t.iter().zip(&trial.x) {
            let _ = writeln!(traj, "{},{t},{},{},{}", trial.id, x[0], x[1], x[2]);
        }
    }
    (traj, table)
}

/// Writes `NAME.csv` and `NAME.trials.csv` as a pair: both or neither replaced
/// (the trajectories first; they carry the table's checksum, so a crash between
/// the two renames leaves a pair the loader refuses). Returns the table's path.
pub fn write_trials(trajectories: &Path, set: &TrialSet) -> Result<PathBuf, DemoError> {
    let (traj, table) = format_trials(set);
    let table_path = trial_table_path(trajectories);
    crate::util::fsutil::write_atomic_all(&[
        (trajectories, traj.as_bytes()),
        (&table_path, table.as_bytes()),
    ])
    .map_err(|(path, error)| DemoError::Write {
        path: path.display().to_string(),
        error,
    })?;
    Ok(table_path)
}

#[cfg(test)]
mod tests {
    use super::*;

    const TABLE: &str = "trial,goal_x,goal_y,goal_z,obstacle_x,obstacle_y,obstacle_z\n\
                         1,0.3,0.3,0.05,0.15,0.15,0.07\n";

    fn samples(id: u32, n: usize) -> String {
        (0..n)
            .map(|i| {
                let s = i as f64 / (n - 1) as f64;
                format!("{id},{},{},{},0.05\n", i as f64 / 100.0, 0.3 * s, 0.3 * s)
            })
            .collect()
    }

    fn parse(traj: &str, table: &str) -> Result<TrialSet, DemoError> {
        parse_trials(traj, "h.csv", table, "h.trials.csv")
    }

    #[test]
    fn a_valid_file_loads_and_round_trips() {
        let text = format!("# synthetic: test\ntrial,t,x,y,z\n{}", samples(1, 20));
        let set = parse(&text, TABLE).unwrap();
        assert!(set.synthetic);
        assert_eq!(set.trials.len(), 1);
        assert!(set.skipped.is_empty());
        let t = &set.trials[0];
        assert_eq!(
            (t.id, t.t.len(), t.goal, t.obstacle[2]),
            (1, 20, [0.3, 0.3, 0.05], 0.07)
        );
        let (a, b) = format_trials(&set);
        let again = parse(&a, &b).unwrap();
        assert_eq!(again, set);
        // A UTF-8 BOM before either file's first line is not part of it.
        let bom = parse(&format!("\u{feff}{a}"), &format!("\u{feff}{b}")).unwrap();
        assert_eq!(bom, set);
    }

    #[test]
    fn bad_trials_are_skipped_with_their_reason() {
        let mut text = String::from("trial,t,x,y,z\n");
        text += &samples(1, 20);
        text += &samples(2, 20).replacen("0.05\n", "NaN\n", 3);
        let mut backwards = samples(3, 20);
        backwards = backwards.replace("3,0.05,", "3,0.5,");
        text += &backwards;
        text += &samples(4, 5);
        text += &samples(5, 20);
        text += &samples(6, 20).replace(",0.05\n", ",50\n");
        let table = format!(
            "{TABLE}2,0.3,0.3,0.05,0.15,0.15,0.07\n3,0.3,0.3,0.05,0.15,0.15,0.07\n\
             4,0.3,0.3,0.05,0.15,0.15,0.07\n6,0.3,0.3,0.05,0.15,0.15,0.07\n7,1,1,1,1,1,1\n\
             1,0.3,0.3,0.05,0.15,0.15,0.07\n"
        );
        let set = parse(&text, &table).unwrap();
        assert!(
            set.trials.is_empty(),
            "{:?}",
            set.trials.iter().map(|t| t.id).collect::<Vec<_>>()
        );
        let reason = |id: u32| {
            set.skipped
                .iter()
                .find(|s| s.trial == id)
                .map(|s| s.reason.clone())
                .unwrap_or_default()
        };
        assert!(reason(1).contains("listed twice"), "{}", reason(1));
        assert!(
            reason(2).contains("z = NaN") && reason(2).contains("line 22"),
            "{}",
            reason(2)
        );
        assert!(reason(3).contains("time must increase"), "{}", reason(3));
        assert!(reason(4).contains("5 samples"), "{}", reason(4));
        assert!(
            reason(5).contains("missing from h.trials.csv"),
            "{}",
            reason(5)
        );
        assert!(reason(6).contains("expected metres"), "{}", reason(6));
        assert!(reason(7).contains("no samples"), "{}", reason(7));
        assert!(set
            .require_trials()
            .unwrap_err()
            .to_string()
            .contains("no valid trials"));
    }

    #[test]
    fn bad_files_are_clear_errors() {
        let ok = format!("trial,t,x,y,z\n{}", samples(1, 20));
        let cases: Vec<(String, &str)> = vec![
            (String::new(), "empty"),
            ("# only a comment\n".into(), "empty"),
            ("trial,t,x,y,z\n".into(), "no samples"),
            ("t,x,y,z\n0,0,0,0\n".into(), "expected \"trial,t,x,y,z\""),
            (format!("{ok}1,0.5,0.1\n"), "3 fields, expected 5"),
            (format!("{ok}1,0.5,0.1,0.1,0.1,0.1\n"), "6 fields"),
            (format!("{ok}x,0.5,0.1,0.1,0.1\n"), "trial is \"x\""),
            (format!("{ok}1,0.5,abc,0.1,0.1\n"), "x is \"abc\""),
            (format!("{ok}-1,0.5,0.1,0.1,0.1\n"), "non-negative integer"),
        ];
        for (text, want) in cases {
            let e = parse(&text, TABLE).unwrap_err().to_string();
            assert!(
                e.contains("h.csv") && e.contains(want),
                "{e:?} lacks {want:?}"
            );
        }
        let e = parse(&ok, "trial,goal_x\n").unwrap_err().to_string();
        assert!(e.contains("h.trials.csv line 1"), "{e}");
    }

    #[test]
    fn megabytes_of_junk_are_an_error_not_a_panic() {
        let mut junk = String::with_capacity(4 << 20);
        let mut state = 12345u64;
        while junk.len() < 4 << 20 {
            state = state
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            let c = (state >> 33) as u8;
            junk.push(match c % 7 {
                0 => ',',
                1 => '\n',
                _ => (b' ' + c % 90) as char,
            });
        }
        assert!(parse(&junk, TABLE).is_err());
        let framed = format!("trial,t,x,y,z\n{junk}");
        let e = parse(&framed, TABLE).unwrap_err().to_string();
        assert!(e.len() < 300, "{e}");
        assert!(parse(&format!("trial,t,x,y,z\n{}", samples(1, 20)), &junk).is_err());
    }

    #[test]
    fn the_link_line_ties_the_trajectories_to_their_table() {
        let text = format!("trial,t,x,y,z\n{}", samples(1, 20));
        let set = parse(&text, TABLE).unwrap();
        let (traj, table) = format_trials(&set);
        assert!(traj.contains(&format!("# {TABLE_LINK} ")), "{traj}");
        // The link is not a comment of the set, and survives a round trip.
        let again = parse(&traj, &table).unwrap();
        assert_eq!(again.comments, set.comments);
        assert_eq!(format_trials(&again), (traj.clone(), table.clone()));
        // Line endings and comments of the table do not break it.
        let crlf = format!("# edited\r\n{}", table.replace('\n', "\r\n"));
        assert!(parse(&traj, &crlf).is_ok());
        // Another table does.
        let other = table.replace("0.15,0.15", "0.15,0.16");
        let e = parse(&traj, &other).unwrap_err().to_string();
        assert!(
            e.starts_with("h.csv and h.trials.csv are not a pair: ") && e.contains("delete"),
            "{e}"
        );
        let bad = traj.replace(TABLE_LINK, &format!("{TABLE_LINK} zz"));
        let e = parse(&bad, &table).unwrap_err().to_string();
        assert!(e.contains("expected 16 hex digits"), "{e}");
        // A file without a link (hand-made, or from elsewhere) loads as before.
        assert!(parse(&text, &other).is_ok());
    }

    #[test]
    fn table_path_sits_beside_the_trajectories() {
        assert_eq!(
            trial_table_path(Path::new("d/a.csv")),
            PathBuf::from("d/a.trials.csv")
        );
        assert_eq!(
            trial_table_path(Path::new("a.txt")),
            PathBuf::from("a.txt.trials.csv")
        );
    }
}
