//! The small experiment specs the end-to-end tests run: one shape, each test choosing its
//! sizes and adding its own keys.

/// A spec of small networks and short episodes (`Tiny::default()` is the one whose run files
/// `tests/precision.rs` stores hashes of); [`toml`](Self::toml) writes it.
#[derive(Debug, Clone)]
pub struct Tiny {
    /// `experiment.name`.
    pub name: &'static str,
    /// `experiment.seeds`.
    pub seeds: usize,
    /// The `algorithm` axis.
    pub algorithms: &'static [&'static str],
    /// The `env.p` axis (empty: none, p = 0).
    pub p: &'static [f64],
    /// More lines of `[grid]`, each ending in a newline.
    pub grid: &'static str,
    /// `env.steps_per_episode`.
    pub steps: usize,
    /// Width of every hidden layer: the actor's two, each critic branch's and the joint one.
    pub width: usize,
    /// `agent.batch_size`.
    pub batch: usize,
    /// `replay.capacity`.
    pub capacity: usize,
    /// `train.episodes`.
    pub episodes: usize,
    /// `train.learning_starts` (None: a full buffer).
    pub learning_starts: Option<usize>,
    /// `train.trajectory_every` (None: the default).
    pub trajectory_every: Option<usize>,
    /// `eval.episodes`.
    pub eval_episodes: usize,
    /// `eval.p`.
    pub eval_p: &'static [f64],
    /// More lines of `[agent]`, each ending in a newline.
    pub agent: &'static str,
    /// More lines of `[train]`, each ending in a newline.
    pub train: &'static str,
    /// TOML after the rest (`[[variant]]` tables).
    pub tail: &'static str,
}

impl Default for Tiny {
    fn default() -> Self {
        Self {
            name: "tiny",
            seeds: 1,
            algorithms: &["aerdpg"],
            p: &[0.25],
            grid: "",
            steps: 100,
            width: 64,
            batch: 32,
            capacity: 1000,
            episodes: 30,
            learning_starts: None,
            trajectory_every: Some(10),
            eval_episodes: 3,
            eval_p: &[0.0, 0.5],
            agent: "",
            train: "",
            tail: "",
        }
    }
}

impl Tiny {
    /// The sizes of the report tests, whose sweeps need many runs but little learning: 50
    /// steps, width 16, batch 16, 500 transitions, 16 episodes, no trajectories, 2
    /// evaluation episodes at p = 0.
    pub fn report_sized() -> Self {
        Self {
            steps: 50,
            width: 16,
            batch: 16,
            capacity: 500,
            episodes: 16,
            trajectory_every: Some(0),
            eval_episodes: 2,
            eval_p: &[0.0],
            ..Self::default()
        }
    }

    /// The spec's text.
    pub fn toml(&self) -> String {
        let w = self.width;
        let mut t = format!(
            "[experiment]\nname = \"{}\"\nseeds = {}\n[grid]\nalgorithm = {:?}\n",
            self.name, self.seeds, self.algorithms
        );
        if !self.p.is_empty() {
            t += &format!("\"env.p\" = {:?}\n", self.p);
        }
        t += self.grid;
        t += &format!(
            "[env]\nsteps_per_episode = {}\n[agent]\nactor_hidden = [{w}, {w}]\n\
             critic_state_hidden = [{w}]\ncritic_action_hidden = [{w}]\n\
             critic_joint_hidden = [{w}]\nbatch_size = {}\n{}",
            self.steps, self.batch, self.agent
        );
        t += &format!(
            "[replay]\ncapacity = {}\n[train]\nepisodes = {}\n",
            self.capacity, self.episodes
        );
        if let Some(n) = self.learning_starts {
            t += &format!("learning_starts = {n}\n");
        }
        if let Some(n) = self.trajectory_every {
            t += &format!("trajectory_every = {n}\n");
        }
        t += self.train;
        t += &format!(
            "[eval]\nepisodes = {}\np = {:?}\n{}",
            self.eval_episodes, self.eval_p, self.tail
        );
        t
    }
}
