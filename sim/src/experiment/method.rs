//! What the experiment compares: the methods (section 4 of the paper, and
//! ACES_local) and the ways a policy is read off a learner.

use std::fmt;
use std::str::FromStr;

/// The methods compared in the paper (section 4), and ACES_local (the
/// paper's draft list: entropy search in the query's own context).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Method {
    /// Uniform random parameters in an environment-drawn context.
    Random,
    /// BO-CPS: environment-drawn context, GP-UCB (κ = 5) over θ.
    BoCpsUcb,
    /// BO-CPS: environment-drawn context, entropy search over θ.
    BoCpsEs,
    /// ACES with one nearest context of the set (N_nn = 1).
    Aces1,
    /// ACES with twenty nearest contexts of the set (N_nn = 20).
    Aces20,
    /// ACES_local: context and θ by entropy search in the query's own context.
    AcesLocal,
}

impl Method {
    /// Every method, in the order of tables and plots.
    pub const ALL: [Method; 6] = [
        Method::Random,
        Method::BoCpsUcb,
        Method::BoCpsEs,
        Method::Aces1,
        Method::Aces20,
        Method::AcesLocal,
    ];

    /// The paper's name, used in tables, plots and CSV rows.
    pub fn name(self) -> &'static str {
        match self {
            Method::Random => "Random",
            Method::BoCpsUcb => "BO-CPS-UCB",
            Method::BoCpsEs => "BO-CPS-ES",
            Method::Aces1 => "ACES_1",
            Method::Aces20 => "ACES_20",
            Method::AcesLocal => "ACES_local",
        }
    }

    /// A lower-case name for the command line and file names.
    pub fn slug(self) -> &'static str {
        match self {
            Method::Random => "random",
            Method::BoCpsUcb => "bo-cps-ucb",
            Method::BoCpsEs => "bo-cps-es",
            Method::Aces1 => "aces-1",
            Method::Aces20 => "aces-20",
            Method::AcesLocal => "aces-local",
        }
    }

    /// Active methods choose the context of each trial; passive ones are
    /// given a context drawn by the environment.
    pub fn is_active(self) -> bool {
        matches!(self, Method::Aces1 | Method::Aces20 | Method::AcesLocal)
    }
}

impl fmt::Display for Method {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for Method {
    type Err = String;

    /// Accepts the paper's name or the slug, in any case.
    fn from_str(s: &str) -> Result<Self, String> {
        Method::ALL
            .into_iter()
            .find(|m| s.eq_ignore_ascii_case(m.name()) || s.eq_ignore_ascii_case(m.slug()))
            .ok_or_else(|| {
                let names: Vec<&str> = Method::ALL.iter().map(|m| m.slug()).collect();
                format!("unknown method `{s}` (one of {})", names.join(", "))
            })
    }
}

/// How the upper-level policy θ = π(s) is read off a learner (the
/// engine's policy kinds): every evaluation reads all of them from the same
/// run, so they are compared on identical trials.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Readout {
    /// C-REPS on the observed trials (the paper's, §IV).
    Creps,
    /// θ maximising the GP's posterior mean in the context (the policy on
    /// the surrogate of the paper's footnote in §IV).
    Model,
    /// C-REPS on rewards predicted by the GP over the context box.
    CrepsModel,
}

impl Readout {
    pub const ALL: [Readout; 3] = [Readout::Creps, Readout::Model, Readout::CrepsModel];

    /// The name used in tables and plots.
    pub fn name(self) -> &'static str {
        match self {
            Readout::Creps => "C-REPS",
            Readout::Model => "model",
            Readout::CrepsModel => "C-REPS on the model",
        }
    }

    /// The name used in CSV rows and file names.
    pub fn slug(self) -> &'static str {
        match self {
            Readout::Creps => "creps",
            Readout::Model => "model",
            Readout::CrepsModel => "creps-model",
        }
    }
}

impl FromStr for Readout {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, String> {
        Readout::ALL
            .into_iter()
            .find(|r| s.eq_ignore_ascii_case(r.slug()))
            .ok_or_else(|| format!("unknown policy readout `{s}`"))
    }
}
