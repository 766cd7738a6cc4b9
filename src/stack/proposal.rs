//! Proposals and confirmation: every object position the core plans from is a
//! proposal it owns, and nothing is dispatched without a fresh confirmation of
//! the plan as it stands. Any change (a new detection, an edit, a drag) bumps
//! the revision, supersedes what it replaces and sends the plan back to
//! pending; a confirmation quotes the revision the operator saw, and a stale
//! one is refused; each dispatch uses up its confirmation.

use crate::geom::scene::{Colour, StackScene};
use serde::{Deserialize, Serialize};

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Status {
    Pending,
    Confirmed,
    Dispatched,
    /// Its plan ran to the end: the object is no longer where it was.
    Done,
    Rejected,
    Superseded,
}

impl std::fmt::Display for Status {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Status::Pending => "pending",
            Status::Confirmed => "confirmed",
            Status::Dispatched => "dispatched",
            Status::Done => "done",
            Status::Rejected => "rejected",
            Status::Superseded => "superseded",
        })
    }
}

/// What a proposal places.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case", tag = "object", content = "colour")]
pub enum Object {
    Cube(Colour),
    Cup,
    Goal,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Proposal {
    pub id: u64,
    pub object: Object,
    pub position: [f64; 3],
    /// The board's revision when it was made.
    pub revision: u64,
    pub status: Status,
    /// "generated", "file s.json", "edit", "detector".
    pub source: String,
}

/// The proposals of one stacking scene and the state of its plan.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Board {
    scene: StackScene,
    /// Grows with every change; a confirmation must quote it.
    revision: u64,
    plan: Status,
    proposals: Vec<Proposal>,
}

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ConfirmError {
    #[error("confirmation of revision {quoted} refused: the plan is now at revision {current} (something changed since it was drawn); look again and confirm that one")]
    Stale { quoted: u64, current: u64 },
    #[error("nothing to confirm: the plan is already {0}")]
    NotPending(Status),
    #[error("revision {0} has no checked plan to confirm yet: wait for \"planned and checked\" and confirm then")]
    NotPlanned(u64),
    #[error("the plan at revision {0} is not confirmed: confirm it first")]
    NotConfirmed(u64),
}

impl Board {
    pub fn new(scene: StackScene, source: &str) -> Board {
        Board::after(0, scene, source)
    }

    /// A board whose first revision follows `previous` (a scene replacing
    /// another keeps the revisions growing, so a revision names one plan).
    pub fn after(previous: u64, scene: StackScene, source: &str) -> Board {
        let mut board = Board {
            scene,
            revision: previous + 1,
            plan: Status::Pending,
            proposals: Vec::new(),
        };
        let objects: Vec<(Object, [f64; 3])> = board
            .scene
            .cubes
            .iter()
            .map(|c| (Object::Cube(c.colour), c.top))
            .chain([
                (Object::Cup, board.scene.cup.base),
                (Object::Goal, board.scene.goal),
            ])
            .collect();
        for (object, position) in objects {
            board.propose(object, position, source);
        }
        board
    }

    fn propose(&mut self, object: Object, position: [f64; 3], source: &str) {
        let id = self.proposals.len() as u64 + 1;
        self.proposals.push(Proposal {
            id,
            object,
            position,
            revision: self.revision,
            status: Status::Pending,
            source: source.to_string(),
        });
    }

    pub fn scene(&self) -> &StackScene {
        &self.scene
    }

    pub fn revision(&self) -> u64 {
        self.revision
    }

    pub fn plan_status(&self) -> Status {
        self.plan
    }

    pub fn proposals(&self) -> &[Proposal] {
        &self.proposals
    }

    /// Moves an object: a new proposal (validated with the rest of the scene),
    /// the old one superseded, the plan back to pending.
    pub fn edit(
        &mut self,
        object: Object,
        position: [f64; 3],
        source: &str,
    ) -> Result<u64, String> {
        let mut scene = self.scene.clone();
        match object {
            Object::Cube(c) => {
                let cube = scene
                    .cubes
                    .iter_mut()
                    .find(|k| k.colour == c)
                    .ok_or("no such cube")?;
                cube.top = position;
            }
            Object::Cup => scene.cup.base = position,
            Object::Goal => scene.goal = position,
        }
        self.scene = scene.validated(source).map_err(|e| e.to_string())?;
        for p in self.proposals.iter_mut().filter(|p| p.object == object) {
            if p.status != Status::Superseded && p.status != Status::Rejected {
                p.status = Status::Superseded;
            }
        }
        self.replan();
        self.propose(object, position, source);
        Ok(self.revision)
    }

    /// The operator's confirmation of the plan as drawn at `revision`.
    pub fn confirm(&mut self, revision: u64) -> Result<(), ConfirmError> {
        if revision != self.revision {
            return Err(ConfirmError::Stale {
                quoted: revision,
                current: self.revision,
            });
        }
        if self.plan != Status::Pending {
            return Err(ConfirmError::NotPending(self.plan));
        }
        self.plan = Status::Confirmed;
        for p in self
            .proposals
            .iter_mut()
            .filter(|p| p.status == Status::Pending)
        {
            p.status = Status::Confirmed;
        }
        Ok(())
    }

    /// The dispatcher's one read: the confirmed scene, once. A second dispatch
    /// needs a fresh confirmation (of a new revision).
    pub fn dispatch(&mut self) -> Result<StackScene, ConfirmError> {
        if self.plan != Status::Confirmed {
            return Err(ConfirmError::NotConfirmed(self.revision));
        }
        self.plan = Status::Dispatched;
        for p in self
            .proposals
            .iter_mut()
            .filter(|p| p.status == Status::Confirmed)
        {
            p.status = Status::Dispatched;
        }
        Ok(self.scene.clone())
    }

    /// The e-stop withdraws a confirmation not yet dispatched: the plan is
    /// pending again, at the same revision, to be confirmed again.
    pub fn withdraw(&mut self) {
        if self.plan != Status::Confirmed {
            return;
        }
        self.plan = Status::Pending;
        for p in self
            .proposals
            .iter_mut()
            .filter(|p| p.status == Status::Confirmed)
        {
            p.status = Status::Pending;
        }
    }

    /// The operator rejects the plan (nothing moves; an edit makes a new one).
    pub fn reject(&mut self) {
        self.plan = Status::Rejected;
        for p in self
            .proposals
            .iter_mut()
            .filter(|p| p.status == Status::Pending)
        {
            p.status = Status::Rejected;
        }
    }

    /// Makes a new revision of an unchanged scene (a replan): the plan and
    /// every object confirmed or dispatched pending again.
    /// The dispatched plan ran to its end: it and its objects are done (a
    /// replan or an edit makes a new plan of them).
    pub fn finish(&mut self) {
        if self.plan != Status::Dispatched {
            return;
        }
        self.plan = Status::Done;
        for p in self
            .proposals
            .iter_mut()
            .filter(|p| p.status == Status::Dispatched)
        {
            p.status = Status::Done;
        }
    }

    pub fn replan(&mut self) -> u64 {
        self.revision += 1;
        self.plan = Status::Pending;
        for p in self.proposals.iter_mut() {
            if matches!(
                p.status,
                Status::Confirmed | Status::Dispatched | Status::Done
            ) {
                p.status = Status::Pending;
            }
        }
        self.revision
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn board() -> Board {
        Board::new(
            crate::geom::scene::StackScene::generate(1, 0.0),
            "generated",
        )
    }

    #[test]
    fn nothing_is_dispatched_without_a_confirmation_of_the_current_revision() {
        let mut b = board();
        assert_eq!(b.revision(), 1);
        assert_eq!(b.proposals().len(), 5);
        assert_eq!(b.dispatch(), Err(ConfirmError::NotConfirmed(1)));
        assert_eq!(
            b.confirm(0),
            Err(ConfirmError::Stale {
                quoted: 0,
                current: 1
            })
        );
        b.confirm(1).unwrap();
        assert!(b.proposals().iter().all(|p| p.status == Status::Confirmed));
        assert!(b.dispatch().is_ok());
        // Used up: the same plan again needs a new confirmation of a new revision.
        assert_eq!(b.dispatch(), Err(ConfirmError::NotConfirmed(1)));
        assert_eq!(
            b.confirm(1),
            Err(ConfirmError::NotPending(Status::Dispatched))
        );
        assert_eq!(
            b.confirm(1).unwrap_err().to_string(),
            "nothing to confirm: the plan is already dispatched"
        );
        let r = b.replan();
        assert_eq!(r, 2);
        // Issue 23: after a stopped run the objects are pending again, as the plan is.
        assert!(b.proposals().iter().all(|p| p.status == Status::Pending));
        b.confirm(2).unwrap();
        assert!(b.dispatch().is_ok());
    }

    #[test]
    fn an_edit_after_a_confirmation_sends_the_plan_back_to_pending() {
        let mut b = board();
        b.confirm(1).unwrap();
        let cup = b.scene().cup.base;
        let moved = [cup[0] + 0.003, cup[1], cup[2]];
        let r = b.edit(Object::Cup, moved, "edit").unwrap();
        assert_eq!(r, 2);
        assert_eq!(b.plan_status(), Status::Pending);
        assert_eq!(b.dispatch(), Err(ConfirmError::NotConfirmed(2)));
        // The confirmation the operator gave for revision 1 does not carry over.
        assert_eq!(
            b.confirm(1),
            Err(ConfirmError::Stale {
                quoted: 1,
                current: 2
            })
        );
        let cups: Vec<Status> = b
            .proposals()
            .iter()
            .filter(|p| p.object == Object::Cup)
            .map(|p| p.status)
            .collect();
        assert_eq!(cups, [Status::Superseded, Status::Pending]);
        assert_eq!(b.scene().cup.base, moved);
        b.confirm(2).unwrap();
        assert_eq!(b.dispatch().unwrap().cup.base, moved);
    }

    #[test]
    fn an_edit_into_a_bad_place_is_refused_and_changes_nothing() {
        let mut b = board();
        let before = b.clone();
        let red = b.scene().cube(Colour::Red).top;
        let e = b.edit(Object::Cup, red, "edit").unwrap_err();
        assert!(e.contains("overlap"), "{e}");
        assert_eq!(b, before);
        assert!(b
            .edit(Object::Goal, [2.0, 0.0, 0.0], "edit")
            .unwrap_err()
            .contains("GOAL"));
    }
}
