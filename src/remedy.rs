//! What a user can do about a refusal, in the domain's words: the services refuse with a
//! [`Refusal`] (what is wrong, and its [`Remedy`]) and never name a command-line flag; the
//! command line words each remedy as the flag that applies it (`commands::hint`).
//!
//! Must not: know the command line.

/// What to do about a refusal.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Remedy {
    /// Complete the sweep in the folder that holds it.
    Resume,
    /// Complete a shard's sweep in its folder before its rows are merged.
    ResumeShard,
    /// Complete the sweep in the folder that holds it, or write into another folder.
    ResumeOrElsewhere,
    /// Write into another folder.
    Elsewhere,
    /// Run on the CPU engine, which takes every model and feature.
    CpuEngine,
    /// Finish the sweep (resume it, or merge its shards), or analyse the rows it holds.
    FinishOrPartial { sharded: bool },
    /// Use the model of this many degrees of freedom.
    Model(u8),
}

impl Remedy {
    /// The remedy in the domain's words.
    pub fn words(self) -> String {
        match self {
            Remedy::Resume => "resume the sweep in its folder".into(),
            Remedy::ResumeShard => "resume that shard's sweep in its folder first".into(),
            Remedy::ResumeOrElsewhere => {
                "resume the sweep in its folder, or write into another folder".into()
            }
            Remedy::Elsewhere => "write into another folder".into(),
            Remedy::CpuEngine => "the CPU engine runs it".into(),
            Remedy::FinishOrPartial { sharded: false } => {
                "resume the sweep, or analyse the rows it holds as a partial sweep".into()
            }
            Remedy::FinishOrPartial { sharded: true } => {
                "merge its shards, or analyse the rows it holds as a partial sweep".into()
            }
            Remedy::Model(n) => format!("the {n}-DOF model takes it"),
        }
    }
}

/// A refusal the user can act on: what is wrong, then what to do.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{message}; {}", remedy.words())]
pub struct Refusal {
    pub message: String,
    pub remedy: Remedy,
}

impl Refusal {
    pub fn new(message: impl Into<String>, remedy: Remedy) -> Self {
        Self {
            message: message.into(),
            remedy,
        }
    }
}
