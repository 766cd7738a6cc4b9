//! Run names that tell runs apart (issue 32): a run is its folder's name
//! (`ibc-s1`) unless another run shown has the same, then as much of its
//! path as tells them apart (`runs/ibc-s1`, `cmp/ibc-s1`). For every view.

use super::{App, Run, RunId};
use std::path::Component;

impl App {
    /// The run's name among all runs of the core (`Run::name` where unique).
    pub fn run_name(&self, id: RunId) -> String {
        let Some(run) = self.run(id) else {
            return format!("run {id}");
        };
        distinct_name(run, self.runs.iter().filter(|r| r.id != id))
    }
}

/// The shortest tail of `run`'s directory that no other run's directory ends
/// with (the whole path if none is shorter), or `Run::name` when no other run
/// shares that name.
pub fn distinct_name<'a>(run: &Run, others: impl Iterator<Item = &'a Run>) -> String {
    let name = run.name();
    let twins: Vec<&Run> = others.filter(|o| o.name() == name).collect();
    let Some(dir) = run.dir.as_ref().filter(|_| !twins.is_empty()) else {
        return name;
    };
    let parts = tail_parts(dir);
    for n in 2..=parts.len() {
        let tail = &parts[parts.len() - n..];
        let shared = twins.iter().any(|t| {
            t.dir
                .as_ref()
                .map(|d| tail_parts(d))
                .is_some_and(|p| p.ends_with(tail))
        });
        if !shared {
            return tail.join("/");
        }
    }
    dir.display().to_string()
}

/// The directory's named parts (`.` and the root left out).
fn tail_parts(dir: &std::path::Path) -> Vec<String> {
    dir.components()
        .filter_map(|c| match c {
            Component::Normal(s) => Some(s.to_string_lossy().into_owned()),
            Component::ParentDir => Some("..".into()),
            _ => None,
        })
        .collect()
}
