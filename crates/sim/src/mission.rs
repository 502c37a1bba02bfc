//! The mission: who goes where, and the phases of the paper's Fig. 6 (form first with
//! v(t) = 0, then move; the target reached; formed again), per team.
//!
//! A **team** is a connected component of the formation graph, led by its member of role
//! `leader` (if any); without a formation every vehicle is a team of its own. A vehicle's
//! **target** is its own `target`, or for a leader without one the scenario's
//! `mission.target`. Each step the mission gives every vehicle a [`Goal`], which the `target`
//! and `formation` task sources turn into tasks:
//!
//! | vehicle | forming | moving | arrived |
//! |---|---|---|---|
//! | leader, or a vehicle with a target and no links | to its X^f slot (anchored, or no links), else the formation feedback | to its target (to its slot if it has none) | stop |
//! | follower with links | formation feedback uᵢ + v(t), v(t) = 0 | uᵢ + v(t), v(t) = the leader's velocity over ground | uᵢ |
//! | vehicle without links or target | hold its start point | hold | hold |
//!
//! A team counts as formed when its largest link error (and, while forming in the anchored
//! reading, its leader's distance to its slot) falls below `formed_threshold`, and as broken
//! again above twice that (hysteresis). The phase switch Forming → Moving happens at the first
//! formation. The mission decides control; [`crate::Simulation`]'s metrics only record it.

use nalgebra::Vector2;

use crate::record::Role;
use crate::scenario::{Anchoring, Scenario};

/// The formation phase of Fig. 6.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Phase {
    /// v(t) = 0: the team forms.
    Forming,
    /// v(t) active: the leader goes to its target.
    Moving,
}

/// What a vehicle is asked to do this step.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Goal {
    /// Go to `target` (m) at up to `speed` (m/s) with the go-to-target task.
    Point {
        /// Where (m).
        target: Vector2<f64>,
        /// Speed bound (m/s).
        speed: f64,
    },
    /// Follow the formation feedback uᵢ plus the team's velocity `feedforward` v(t) (m/s).
    Formation {
        /// v(t) (m/s).
        feedforward: Vector2<f64>,
    },
    /// Mission over: stop.
    Stop,
}

/// What kind of goal a vehicle has, fixed for a run.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Kind {
    /// It leads its team (or itself, to its own target).
    Leader,
    /// A follower with formation links.
    Linked,
    /// Neither: it holds its start point.
    Lone,
}

/// One team: a connected component of the formation graph (or a lone vehicle).
#[derive(Clone, Debug, PartialEq)]
pub struct Team {
    /// The leader (role `leader`, or the vehicle itself for a lone vehicle with a target).
    pub leader: Option<usize>,
    /// Members, in index order.
    pub members: Vec<usize>,
    /// The formation links among the members (indices into the graph).
    pub links: Vec<usize>,
    /// The phase.
    pub phase: Phase,
    /// Whether the team counts as formed now (hysteresis).
    pub formed: bool,
    /// Whether it has ever formed.
    pub ever_formed: bool,
    /// Whether its error was below `formed_threshold` at the last update (without the
    /// hysteresis of `formed`).
    pub within_threshold: bool,
}

/// What changed at one mission update, per team (indices into [`MissionState::teams`]).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct TeamEvent {
    /// Formed for the first time (the phase switch).
    pub first_formed: bool,
    /// Formed again after having been broken.
    pub reformed: bool,
}

/// The mission's state: teams, phases, goals and arrivals.
#[derive(Clone, Debug)]
pub struct MissionState {
    teams: Vec<Team>,
    team_of: Vec<usize>,
    /// The vehicle's target (its own, or the mission's for a leader without one).
    targets: Vec<Option<Vector2<f64>>>,
    /// Speed bound toward the target (m/s): the vehicle's `speed` or the mission's, for a
    /// leader of followers at most the slowest follower's bound / (1 + `follower_headroom`).
    speeds: Vec<f64>,
    /// X^f slot, or the start point without a formation (m).
    slots: Vec<Vector2<f64>>,
    starts: Vec<Vector2<f64>>,
    anchored: bool,
    has_links: Vec<bool>,
    /// Each vehicle's team leader (cached from the teams: read per vehicle and step).
    lead: Vec<Option<usize>>,
    /// Each vehicle's formation links to its team leader and to other vehicles (W_L, W_F; a
    /// link given twice counts twice): fixed for a run, read per step by the turn-limited
    /// formation feedback.
    link_counts: Vec<(u32, u32)>,
    kind: Vec<Kind>,
    /// The vehicles with a target (the arrival check runs over these only).
    with_target: Vec<usize>,
    /// Speed bound of each vehicle (m/s).
    max_speeds: Vec<f64>,
    /// Whether each vehicle is underactuated (marine): it keeps station at its target after
    /// arriving, instead of stopping.
    underactuated: Vec<bool>,
    arrival: Vec<Option<f64>>,
    goals: Vec<Goal>,
    /// v(t) of each team this step (m/s).
    team_velocity: Vec<Vector2<f64>>,
    events: Vec<TeamEvent>,
    threshold: f64,
    tolerance: f64,
    /// Number of teams with formation links.
    linked_teams: usize,
}

impl MissionState {
    /// The mission of `scenario` at t = 0 (the scenario is validated).
    pub fn new(scenario: &Scenario) -> Self {
        let n = scenario.vehicles.len();
        let graph = scenario.formation.as_ref().map(|f| &f.graph);
        let labels: Vec<usize> = match graph {
            Some(g) => g.component_labels(),
            None => (0..n).collect(),
        };
        let count = labels.iter().copied().max().map_or(0, |m| m + 1);
        let mut teams: Vec<Team> = (0..count)
            .map(|_| Team {
                leader: None,
                members: Vec::new(),
                links: Vec::new(),
                phase: Phase::Forming,
                formed: false,
                ever_formed: false,
                within_threshold: false,
            })
            .collect();
        for (i, &t) in labels.iter().enumerate() {
            teams[t].members.push(i);
        }
        if let Some(g) = graph {
            for (k, (tail, _)) in g.links().enumerate() {
                teams[labels[tail]].links.push(k);
            }
        }
        let mut has_links = vec![false; n];
        for team in &mut teams {
            let linked = !team.links.is_empty();
            for &i in &team.members {
                has_links[i] = linked;
            }
            team.leader = team
                .members
                .iter()
                .copied()
                .find(|&i| scenario.vehicles[i].role == Role::Leader)
                .or_else(|| {
                    // A lone vehicle with its own target leads itself.
                    (team.members.len() == 1 && scenario.vehicles[team.members[0]].target.is_some())
                        .then_some(team.members[0])
                });
            let moving = !scenario.mission.form_first || !linked;
            team.phase = if moving {
                Phase::Moving
            } else {
                Phase::Forming
            };
        }
        let starts: Vec<Vector2<f64>> = scenario
            .vehicles
            .iter()
            .map(|v| v.initial.eta.xy())
            .collect();
        let slots = match &scenario.formation {
            Some(f) => f.positions.clone(),
            None => starts.clone(),
        };
        let targets: Vec<Option<Vector2<f64>>> = scenario
            .vehicles
            .iter()
            .enumerate()
            .map(|(i, v)| {
                let leads = teams[labels[i]].leader == Some(i);
                v.target
                    .or(if leads { scenario.mission.target } else { None })
                    .filter(|_| leads)
            })
            .collect();
        let max_speeds: Vec<f64> = scenario
            .vehicles
            .iter()
            .map(|v| v.model.max_speed())
            .collect();
        let mut speeds: Vec<f64> = scenario
            .vehicles
            .iter()
            .map(|v| v.speed.unwrap_or(scenario.mission.speed))
            .collect();
        // A leader of followers leaves them `follower_headroom` to catch up with (Fig. 13f).
        let headroom = 1.0 + scenario.mission.follower_headroom;
        for team in teams.iter().filter(|t| !t.links.is_empty()) {
            let Some(l) = team.leader else { continue };
            let slowest = team
                .members
                .iter()
                .filter(|&&m| m != l)
                .map(|&m| max_speeds[m])
                .fold(f64::INFINITY, f64::min);
            speeds[l] = speeds[l].min(slowest / headroom);
        }
        let count = teams.len();
        let linked_teams = teams.iter().filter(|t| !t.links.is_empty()).count();
        let lead: Vec<Option<usize>> = labels.iter().map(|&t| teams[t].leader).collect();
        let kind = (0..n)
            .map(|i| {
                if lead[i] == Some(i) {
                    Kind::Leader
                } else if has_links[i] {
                    Kind::Linked
                } else {
                    Kind::Lone
                }
            })
            .collect();
        let targets: Vec<Option<Vector2<f64>>> = targets;
        let link_counts = (0..n)
            .map(|i| {
                graph.map_or((0, 0), |g| {
                    g.neighbors(towfleet_graph::NodeId(i))
                        .fold((0, 0), |(l, f), (_, j, _)| {
                            if lead[i] == Some(j.0) {
                                (l + 1, f)
                            } else {
                                (l, f + 1)
                            }
                        })
                })
            })
            .collect();
        let with_target = (0..n).filter(|&i| targets[i].is_some()).collect();
        Self {
            kind,
            with_target,
            max_speeds,
            underactuated: scenario
                .vehicles
                .iter()
                .map(|v| matches!(v.model, towfleet_dynamics::VehicleModel::Marine { .. }))
                .collect(),
            lead,
            link_counts,
            team_of: labels,
            teams,
            targets,
            speeds,
            slots,
            starts,
            anchored: scenario
                .formation
                .as_ref()
                .is_some_and(|f| f.anchoring == Anchoring::Anchored),
            has_links,
            arrival: vec![None; n],
            goals: vec![Goal::Stop; n],
            team_velocity: vec![Vector2::zeros(); count],
            events: vec![TeamEvent::default(); count],
            threshold: scenario.mission.formed_threshold,
            tolerance: scenario.mission.target_tolerance,
            linked_teams,
        }
    }

    /// The teams.
    pub fn teams(&self) -> &[Team] {
        &self.teams
    }

    /// The team of vehicle `i`.
    #[inline]
    pub fn team_of(&self, i: usize) -> usize {
        self.team_of[i]
    }

    /// The leader of vehicle `i`'s team, if it has one.
    #[inline]
    pub fn leader_of(&self, i: usize) -> Option<usize> {
        self.lead[i]
    }

    /// Vehicle `i`'s formation links to its team leader and to other vehicles (W_L, W_F).
    #[inline]
    pub fn link_counts(&self, i: usize) -> (u32, u32) {
        self.link_counts[i]
    }

    /// Whether vehicle `i`'s mission is over: it, or its team's leader, reached its target.
    #[inline]
    pub fn done(&self, i: usize) -> bool {
        self.arrival[self.lead[i].unwrap_or(i)].is_some()
    }

    /// Whether vehicle `i` follows its formation links (a follower of a team with links): its
    /// goal is its slot, which it still has to hold after its leader arrived.
    #[inline]
    pub fn is_linked(&self, i: usize) -> bool {
        self.kind[i] == Kind::Linked
    }

    /// The phase of vehicle `i`'s team.
    #[inline]
    pub fn phase_of(&self, i: usize) -> Phase {
        self.teams[self.team_of[i]].phase
    }

    /// Vehicle `i`'s target (m), if it has one.
    pub fn target(&self, i: usize) -> Option<Vector2<f64>> {
        self.targets[i]
    }

    /// Sets vehicle `i`'s target (m) between steps: it is going there from the next step on,
    /// as if it had not arrived (its arrival is cleared). `i` must be a vehicle's index.
    pub fn set_target(&mut self, i: usize, target: Vector2<f64>) {
        self.targets[i] = Some(target);
        if let Err(k) = self.with_target.binary_search(&i) {
            self.with_target.insert(k, i);
        }
        self.arrival[i] = None;
    }

    /// When vehicle `i` reached its target (s), if it has.
    #[inline]
    pub fn arrival(&self, i: usize) -> Option<f64> {
        self.arrival[i]
    }

    /// Every vehicle's arrival time (s), `None` for not (yet) or no target.
    pub fn arrivals(&self) -> &[Option<f64>] {
        &self.arrival
    }

    /// Vehicle `i`'s goal this step.
    #[inline(always)]
    pub fn goal(&self, i: usize) -> Goal {
        match self.kind[i] {
            Kind::Leader => self.goals[i],
            Kind::Linked => Goal::Formation {
                feedforward: self.team_velocity[self.team_of[i]],
            },
            Kind::Lone => Goal::Point {
                target: self.starts[i],
                speed: self.max_speeds[i],
            },
        }
    }

    /// The team events of the last [`update`](Self::update).
    pub fn events(&self) -> &[TeamEvent] {
        &self.events
    }

    /// True when every vehicle with a target has reached it and every team with links is
    /// formed, its error below `formed_threshold` now (the `stop_at_target` condition); false
    /// when no vehicle has a target.
    pub fn accomplished(&self) -> bool {
        let mut any = false;
        for (t, a) in self.targets.iter().zip(&self.arrival) {
            if t.is_some() {
                any = true;
                if a.is_none() {
                    return false;
                }
            }
        }
        any && self
            .teams
            .iter()
            .all(|t| t.links.is_empty() || (t.formed && t.within_threshold))
    }

    /// The leader's distance to its X^f slot while its team forms in the anchored reading
    /// (m), else 0.
    pub fn leader_slot_error(&self, team: usize, positions: &[Vector2<f64>]) -> f64 {
        let t = &self.teams[team];
        match t.leader {
            Some(l) if self.anchored && t.phase == Phase::Forming && !t.links.is_empty() => {
                (positions[l] - self.slots[l]).norm()
            }
            _ => 0.0,
        }
    }

    /// Vehicle `i`'s goal error (m): a vehicle with a target, its distance to the target once
    /// moving (to its slot while forming, anchored); a follower with links, the largest error of
    /// its links (`link_error[i]`, the per-vehicle maximum the engine keeps); otherwise its
    /// distance to its start point.
    #[inline]
    pub fn goal_error(&self, i: usize, positions: &[Vector2<f64>], link_error: &[f64]) -> f64 {
        match self.kind[i] {
            Kind::Leader => {
                let t = self.team_of[i];
                match self.targets[i] {
                    Some(target) if self.teams[t].phase == Phase::Moving => {
                        (positions[i] - target).norm()
                    }
                    _ => self.leader_slot_error(t, positions),
                }
            }
            Kind::Linked => link_error[i],
            Kind::Lone => (positions[i] - self.starts[i]).norm(),
        }
    }

    /// The goals of this step, from the phases and the vehicles' state: v(t) of each team is
    /// its leader's velocity over ground while it moves and has not arrived (Fig. 6). O(teams).
    pub fn plan_goals(&mut self, velocities: &[Vector2<f64>]) {
        for (t, team) in self.teams.iter().enumerate() {
            self.team_velocity[t] = Vector2::zeros();
            let Some(i) = team.leader else { continue };
            let speed = self.speeds[i].min(self.max_speeds[i]);
            self.goals[i] = if self.arrival[i].is_some() {
                // Mission over. A kinematic leader stops (a zero velocity reference: it stays
                // where it is). A marine one keeps station on its target: it would drift on
                // its momentum otherwise, and the go-to-target gain capped at κ·r_max (the
                // approach rule of the mission sources) lets it hold a point without orbiting
                // it, within the guidance's hover deadband.
                match self.targets[i] {
                    Some(target) if self.underactuated[i] => Goal::Point { target, speed },
                    _ => Goal::Stop,
                }
            } else {
                match (team.phase, self.targets[i]) {
                    (Phase::Moving, Some(target)) => Goal::Point { target, speed },
                    _ if self.anchored || !self.has_links[i] => Goal::Point {
                        target: self.slots[i],
                        speed,
                    },
                    _ => Goal::Formation {
                        feedforward: Vector2::zeros(),
                    },
                }
            };
            // The feed-forward is the leader's motion on a goal of its own while it moves; a
            // leader on the formation feedback (shape only, no target) moves with the team,
            // and its feedback taken as every follower's feed-forward would move the centroid.
            if team.phase == Phase::Moving
                && self.arrival[i].is_none()
                && !matches!(self.goals[i], Goal::Formation { .. })
            {
                self.team_velocity[t] = velocities[i];
            }
        }
    }

    /// Updates phases, formation flags and arrivals with the state at `time`: `link_errors_sq`
    /// are the formation's squared link errors (m²). Returns true if some team formed for the
    /// first time.
    pub fn update(
        &mut self,
        time: f64,
        positions: &[Vector2<f64>],
        link_errors_sq: &[f64],
    ) -> bool {
        let thr = self.threshold;
        let mut any = false;
        let linked_teams = self.linked_teams;
        for t in 0..self.teams.len() {
            self.events[t] = TeamEvent::default();
            if self.teams[t].links.is_empty() {
                continue;
            }
            // One team: its error is every link's, the largest of all (one pass fewer).
            let links: &[usize] = if linked_teams == 1 {
                &[]
            } else {
                &self.teams[t].links
            };
            // `>`, not `f64::max`: the same maximum (NaN errors skipped either way; squares are
            // never −0) without max's NaN handling.
            let larger = |m: f64, e: f64| if e > m { e } else { m };
            let error = if linked_teams == 1 {
                link_errors_sq.iter().copied().fold(0.0, larger)
            } else {
                links.iter().map(|&k| link_errors_sq[k]).fold(0.0, larger)
            }
            .sqrt();
            let slot = self.leader_slot_error(t, positions);
            let team = &mut self.teams[t];
            team.within_threshold = error < thr && slot < thr;
            if !team.formed && team.within_threshold {
                team.formed = true;
                team.phase = Phase::Moving;
                if team.ever_formed {
                    self.events[t].reformed = true;
                } else {
                    team.ever_formed = true;
                    self.events[t].first_formed = true;
                    any = true;
                }
            } else if team.formed && error > 2.0 * thr {
                team.formed = false;
            }
        }
        for &i in &self.with_target {
            if let Some(target) = self.targets[i]
                && self.arrival[i].is_none()
                && self.teams[self.team_of[i]].phase == Phase::Moving
                && (positions[i] - target).norm() <= self.tolerance
            {
                self.arrival[i] = Some(time);
            }
        }
        any
    }
}
