//! Pooling the shards of one campaign into the results of the whole: the checks and the
//! pooling that `thaus campaign merge` and the Python package's `campaign_merge` share.
//!
//! A shard is identified by its [`CampaignId`] (what must agree for records to be resumed
//! or pooled) and holds its [`EpisodeResult`]s. [`merge_shards`] checks that the shards
//! are of one campaign (the same scenario file by content hash, seed, runs, controllers
//! and shard count), disjoint and complete (naming any missing shard), each with exactly
//! its records, and returns the pooled [`Campaign`], its episodes sorted by (episode,
//! controller): since an episode depends on (S, k, controller) alone, that is the
//! unsharded campaign's result, bit for bit.

use std::time::Duration;

use crate::GoalGeometry;
use crate::campaign::{Campaign, CampaignSettings, EpisodeResult, Shard, episode_count};

/// Which campaign a set of records belongs to: what must agree for its records to be
/// resumed or pooled, and what a summary repeats.
#[derive(Debug, Clone, PartialEq)]
pub struct CampaignId {
    /// SHA-256 of the scenario file's bytes, lower-case hex.
    pub scenario_sha256: String,
    /// The scenario's name.
    pub scenario: String,
    /// The scenario file as given.
    pub file: String,
    /// Episodes N of the whole campaign.
    pub runs: u64,
    /// The campaign seed S.
    pub seed: u64,
    /// The shard the records are of.
    pub shard: Shard,
    /// The controllers, in campaign order.
    pub controllers: Vec<String>,
    /// Steps per episode, as the summary reports them.
    pub steps_per_episode: usize,
    /// The time step (s).
    pub dt: f64,
    /// The combined collision radius R (m).
    pub collision_radius: f64,
}

impl CampaignId {
    /// Why records of `other` cannot be taken as records of `self`, or `None` when they
    /// are of the same campaign. `same_shard` also asks for the same shard (resuming)
    /// rather than the same shard count (pooling).
    pub fn mismatch(&self, other: &CampaignId, same_shard: bool) -> Option<String> {
        if other.scenario_sha256 != self.scenario_sha256 {
            return Some(format!(
                "its scenario file differs (SHA-256 {} from {}, not {} from {})",
                short(&other.scenario_sha256),
                other.file,
                short(&self.scenario_sha256),
                self.file
            ));
        }
        if other.seed != self.seed {
            return Some(format!("it is of --seed {}, not {}", other.seed, self.seed));
        }
        if other.runs != self.runs {
            return Some(format!("it is of --runs {}, not {}", other.runs, self.runs));
        }
        if other.controllers != self.controllers {
            return Some(format!(
                "it is of the controllers {:?}, not {:?}",
                other.controllers, self.controllers
            ));
        }
        if same_shard && other.shard != self.shard {
            return Some(format!(
                "it is of --shard {}, not {}",
                other.shard, self.shard
            ));
        }
        if !same_shard && other.shard.count != self.shard.count {
            return Some(format!(
                "it is shard {}, of {} shards, not {}",
                other.shard, other.shard.count, self.shard.count
            ));
        }
        None
    }
}

fn short(hash: &str) -> &str {
    &hash[..hash.len().min(12)]
}

/// The records of one shard, as [`merge_shards`] takes them.
#[derive(Debug, Clone)]
pub struct ShardRecords {
    /// How messages name the shard (its directory, or its position in a list).
    pub label: String,
    /// Its campaign.
    pub id: CampaignId,
    /// Its records, one per (episode of the shard, controller).
    pub episodes: Vec<EpisodeResult>,
}

/// Why shards cannot be pooled; the message names the shard by its label.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{0}")]
pub struct MergeError(pub String);

/// Checks the shards and pools them into the whole campaign (see the module docs): its
/// [`CampaignId`] (shard [`Shard::ALL`]) and its [`Campaign`], whose settings carry the
/// runs, seed and collision radius (the goal is not used again: the statistics are of the
/// recorded measures) and whose wall time is zero (the caller adds the shards' up).
///
/// # Errors
/// No shard is given; two shards are of different campaigns; two are the same shard; a
/// shard does not hold exactly one record per (episode of it, controller); or a shard of
/// the count is missing.
pub fn merge_shards(parts: Vec<ShardRecords>) -> Result<(CampaignId, Campaign), MergeError> {
    let err = |s: String| Err(MergeError(s));
    let Some(first) = parts.first() else {
        return err("no shard to merge".into());
    };
    let id = first.id.clone();
    let first_label = first.label.clone();
    let mut by_index: Vec<Option<&str>> = vec![None; id.shard.count as usize];
    for p in &parts {
        if let Some(why) = id.mismatch(&p.id, false) {
            return err(format!(
                "{} cannot be pooled with {first_label}: {why}",
                p.label
            ));
        }
        let Some(slot) = by_index.get_mut(p.id.shard.index as usize) else {
            return err(format!("{}: shard {} is not valid", p.label, p.id.shard));
        };
        if let Some(other) = slot {
            return err(format!(
                "{other} and {} are both shard {}",
                p.label, p.id.shard
            ));
        }
        *slot = Some(&p.label);
        let expected = episode_count(id.runs, p.id.shard) * id.controllers.len() as u64;
        let mut keys: Vec<(u64, usize)> = p
            .episodes
            .iter()
            .map(|e| (e.episode, e.controller))
            .collect();
        keys.sort_unstable();
        keys.dedup();
        if p.episodes.len() as u64 != expected
            || keys.len() != p.episodes.len()
            || p.episodes.iter().any(|e| {
                !p.id.shard.contains(e.episode)
                    || e.episode >= id.runs
                    || e.controller >= id.controllers.len()
            })
        {
            return err(format!(
                "{}: holds {} records of shard {}, not its {expected}",
                p.label,
                p.episodes.len(),
                p.id.shard
            ));
        }
    }
    let missing: Vec<String> = by_index
        .iter()
        .enumerate()
        .filter(|(_, d)| d.is_none())
        .map(|(i, _)| format!("{}/{}", i + 1, id.shard.count))
        .collect();
    if !missing.is_empty() {
        return err(format!(
            "the shards are incomplete: missing --shard {} of the {} shards",
            missing.join(", "),
            id.shard.count
        ));
    }
    let mut episodes: Vec<EpisodeResult> = parts.into_iter().flat_map(|p| p.episodes).collect();
    episodes.sort_by_key(|e| (e.episode, e.controller));
    let whole = CampaignId {
        shard: Shard::ALL,
        ..id
    };
    let c = Campaign {
        settings: CampaignSettings {
            runs: whole.runs,
            seed: whole.seed,
            shard: Shard::ALL,
            threads: None,
            collision_radius: whole.collision_radius,
            goal: GoalGeometry {
                port_offset: 0.0,
                lookahead: 0.0,
                reference: 0,
            },
        },
        controllers: whole.controllers.clone(),
        episodes,
        wall_time: Duration::ZERO,
    };
    Ok((whole, c))
}
