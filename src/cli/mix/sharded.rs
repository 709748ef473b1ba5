//! `mix --shard I/N`: readying OUT for a run (unsharded or one shard), under the writers' locks,
//! and what a shard records; the sharding itself is [`lasermix::mix::shards`].

use super::{areas, azimuth_areas, entry_id, seed, strategy_name, MixArgs, PairEntry};
use lasermix::mix::shards::{self, PairFailure, ShardRun};
use lasermix::output::folder::{self, MIX};
use lasermix::output::lock::{self, CacheLock};
use sha2::Digest;

/// The inputs and options that decide a mix run's outputs (everything but the shard, the threads
/// and the printing): shards of one run must agree on them.
pub fn params(a: &MixArgs, ids: &[PairEntry]) -> serde_json::Value {
    let mut h = sha2::Sha256::new();
    for (ea, eb, n, unl) in ids {
        h.update(format!("{} {} {n:?} {unl}\n", entry_id(ea), entry_id(eb)).as_bytes());
    }
    let pairs: String = h.finalize().iter().map(|b| format!("{b:02x}")).collect();
    let path = |p: &Option<std::path::PathBuf>| p.as_ref().map(|p| p.display().to_string());
    serde_json::json!({
        "root": path(&a.root),
        "cache": path(&a.cache),
        "dataset": format!("{:?}", a.dataset),
        "sensor": format!("{:?}", a.sensor.sensor),
        "strategy": strategy_name(a.strategy),
        "areas": areas(a),
        "pitch": a.pitch.map(|p| [p.up, p.down]),
        "azimuth_areas": azimuth_areas(a),
        "polarmix_classes": a.polarmix_classes,
        "swap_ratio": a.swap_ratio,
        "rotate_paste_ratio": a.rotate_paste_ratio,
        "seed": seed(a),
        "pseudo_labels": path(&a.pseudo_labels),
        "first_only": a.first_only,
        "preview": a.preview,
        "label_space": format!("{:?}", a.label_space),
        "pairs": {"count": ids.len(), "sha256": pairs},
    })
}

/// A run's hold on OUT: the locks, and a shard's record.
pub struct Ready {
    pub _lock: CacheLock,
    pub record: Option<ShardRun>,
}

/// Readies OUT for the run of `ids` (all pairs of the run): every refusal first (nothing written),
/// then the folder is created and locked (one writer per folder, or per shard), checked again
/// under the lock, and readied by [`folder::prepare`] (unsharded) or [`folder::prepare_shard`];
/// a shard then writes its record, unfinished.
pub fn ready(a: &MixArgs, ids: &[PairEntry]) -> anyhow::Result<Ready> {
    let params = params(a, ids);
    let fp = shards::fingerprint(&params);
    let check = || -> lasermix::core::error::Result<()> {
        shards::check_out(&a.out, a.shard, &fp)?;
        match a.shard {
            None => {
                folder::check(&a.out, a.overwrite, &MIX)?;
            }
            Some(s) => {
                folder::check_shard(&a.out, a.overwrite, &MIX, &|p| shards::owns(s, p))?;
            }
        }
        Ok(())
    };
    // a folder another writer holds is refused naming it, whatever its contents
    lock::unless_busy(&a.out, &lock::MIX, check())?;
    let held = folder::lock_out(&a.out, a.shard, &lock::MIX)?;
    // another writer may have written between the check and the lock
    check()?;
    let record = match a.shard {
        None => {
            folder::prepare(&a.out, a.overwrite, &MIX)?;
            None
        }
        Some(s) => {
            folder::prepare_shard(&a.out, a.overwrite, &MIX, &|p| shards::owns(s, p))?;
            let r = ShardRun::start(s, params, ids.len(), a.cache.is_some());
            shards::write_record(&a.out, &r)?;
            Some(r)
        }
    };
    Ok(Ready {
        _lock: held,
        record,
    })
}

/// Whether pair `k` is this run's.
pub fn takes(a: &MixArgs, k: usize) -> bool {
    a.shard.is_none_or(|s| s.takes(k))
}

/// The pairs that failed, as reported (`Printer::fail`) and kept for a shard's record.
#[derive(Default)]
pub struct Failures(pub Vec<PairFailure>);

impl Failures {
    pub fn add(&mut self, p: &super::Printer, pair: usize, item: String, error: String) {
        p.fail(&item, &error);
        self.0.push(PairFailure { pair, item, error });
    }
}

/// With `--shard`: prints the shard and the share of the pairs it takes; the pairs this run takes.
pub fn shard_line(p: &super::Printer, a: &MixArgs, pairs: usize) -> usize {
    match a.shard {
        Some(s) => {
            let taken = (0..pairs).filter(|&k| s.takes(k)).count();
            p.line(format!(
                "shard {s}: {taken} of the {pairs} pairs (pair k goes to shard k mod {})",
                s.count
            ));
            taken
        }
        None => pairs,
    }
}

/// A shard's record, finished: its outputs and failures.
pub fn finish_record(
    out: &std::path::Path,
    r: &mut ShardRun,
    outputs: usize,
    failures: &Failures,
) -> anyhow::Result<()> {
    r.outputs = outputs;
    r.failed = failures.0.clone();
    r.finished = true;
    Ok(shards::write_record(out, r)?)
}
