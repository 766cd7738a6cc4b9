//! Evaluations in the core: a policy over the test scenes in the background,
//! its progress and its report. Its own messages (`EvalMsg`) and update.

use super::refusal::{Refusal, Task};
use super::{policy_source, Effect, PolicyChoice, Run};
use crate::rl::agent::AgentKind;
use crate::rl::eval::EvalReport;

#[derive(Debug, Clone, PartialEq)]
pub enum EvalStatus {
    Running { done: usize, total: usize },
    Done(Box<EvalReport>),
    Failed(String),
}

/// A background evaluation of one policy (100 test episodes + the fixed goal).
#[derive(Debug, Clone, PartialEq)]
pub struct EvalJob {
    pub id: usize,
    pub label: String,
    /// The agent, once known (for the paper's numbers beside ours).
    pub agent: Option<AgentKind>,
    pub status: EvalStatus,
}

/// A view asks for an evaluation; the runtime says how it goes.
#[derive(Debug, Clone, PartialEq)]
pub enum EvalMsg {
    Start {
        policy: PolicyChoice,
        episodes: usize,
        seed: u64,
    },
    Progress {
        job: usize,
        done: usize,
        total: usize,
    },
    Agent {
        job: usize,
        agent: AgentKind,
    },
    Done {
        job: usize,
        report: Box<EvalReport>,
    },
    Failed {
        job: usize,
        message: String,
    },
}

/// Applies one message to the jobs (`runs` name the runs' policies): the work
/// to do (a refusal is `Effect::Refuse`) and an error for the operator.
pub fn update(
    jobs: &mut Vec<EvalJob>,
    runs: &[Run],
    msg: EvalMsg,
) -> (Vec<Effect>, Option<String>) {
    let run = |id: usize| runs.iter().find(|r| r.id == id);
    match msg {
        EvalMsg::Start {
            policy,
            episodes,
            seed,
        } => {
            let id = jobs.last().map_or(0, |j| j.id + 1);
            let label = match &policy {
                PolicyChoice::Shipped(s) => s.label().to_string(),
                PolicyChoice::Run(id) => run(*id).map_or("a run".into(), |r| {
                    format!("{} at episode {}", r.name(), r.episode())
                }),
                PolicyChoice::File(path) => path.display().to_string(),
            };
            let agent = match &policy {
                PolicyChoice::Shipped(s) => Some(s.agent()),
                PolicyChoice::Run(id) => run(*id).map(|r| r.agent),
                PolicyChoice::File(_) => None,
            };
            let (status, effects) = match policy_source(runs, &policy) {
                Ok(policy) => (
                    EvalStatus::Running {
                        done: 0,
                        total: episodes,
                    },
                    vec![Effect::Evaluate {
                        job: id,
                        policy,
                        episodes,
                        seed,
                    }],
                ),
                Err(e) => (
                    EvalStatus::Failed(e.clone()),
                    vec![Effect::Refuse(Refusal::new(Task::Evaluation, e))],
                ),
            };
            jobs.push(EvalJob {
                id,
                label,
                agent,
                status,
            });
            (effects, None)
        }
        EvalMsg::Progress {
            job: id,
            done,
            total,
        } => {
            if let Some(j) = jobs.iter_mut().find(|j| j.id == id) {
                j.status = EvalStatus::Running { done, total };
            }
            (vec![], None)
        }
        EvalMsg::Agent { job: id, agent } => {
            if let Some(j) = jobs.iter_mut().find(|j| j.id == id) {
                j.agent = Some(agent);
            }
            (vec![], None)
        }
        EvalMsg::Done { job: id, report } => {
            if let Some(j) = jobs.iter_mut().find(|j| j.id == id) {
                j.status = EvalStatus::Done(report);
            }
            (vec![], None)
        }
        EvalMsg::Failed { job: id, message } => {
            if let Some(j) = jobs.iter_mut().find(|j| j.id == id) {
                j.status = EvalStatus::Failed(message.clone());
            }
            (vec![], Some(message))
        }
    }
}
