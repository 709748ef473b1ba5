//! The library's advice ([`Advice`]) worded as this command line's flags: the one place where an
//! error learns which option would help. Every error the binary prints goes through [`explain`].

use lasermix::core::error::{Advice, Error, Reported};
use lasermix::input::sensor::How;

/// What the user can do, in flags.
pub fn advice(a: Advice) -> String {
    match a {
        Advice::DropInvalid => "pass --drop-invalid to drop such points".into(),
        Advice::FollowSymlinks => "pass --follow-symlinks to follow links you trust".into(),
        Advice::RecordBudget => "--max-record-bytes raises the budget".into(),
        Advice::OverwriteOrElsewhere => {
            "pass --overwrite to replace the previous outputs, or choose another --out".into()
        }
        Advice::OverwriteShardOrElsewhere => {
            "pass --overwrite to replace them (only this shard's), or choose another --out".into()
        }
        Advice::Elsewhere => "choose another --out".into(),
        Advice::OutsideInputs => "choose an output folder outside every input".into(),
        Advice::MoveAwayOrElsewhere => "move it away or choose another --out".into(),
        Advice::SameShardCountOrElsewhere => {
            "give every shard the same N in --shard I/N, or choose another --out".into()
        }
        Advice::SameOptionsOrElsewhere => {
            "the shards of one run must be given the same inputs and options, or choose another --out"
                .into()
        }
        Advice::RunAsShardsOrElsewhere => {
            "run the shards with --shard I/N, or choose another --out".into()
        }
        Advice::ElsewhereOrRemoveShards => {
            "choose another --out, or remove the other run's shard files".into()
        }
        Advice::RerunShard => "rerun it with --overwrite".into(),
        Advice::RerunOver => "run it again with --overwrite, which starts it over".into(),
        Advice::WaitOrShard => {
            "wait for it to end, or give each writer its own --shard I/N".into()
        }
        Advice::WaitOrElsewhere => "wait for it to end, or choose another --out".into(),
        Advice::GiveShard => "give --shard I/N".into(),
        Advice::GiveSensor => "give --sensor".into(),
        Advice::SeparateOrGiveSensor => "convert or mix them separately, or give --sensor".into(),
        Advice::RingRows { rows } => format!(
            "give --range with at least {rows} rows, or the scans' own sensor as --sensor"
        ),
        Advice::ModelRange { height, width } => format!(
            "give --range {height}x{width} for this model; the image is the sensor's or the dataset's preset unless --range is given"
        ),
        Advice::BatchBudget => "--max-batch-bytes raises the budget; a smaller --batch needs less".into(),
        Advice::RunBudget => "--max-run-bytes raises the budget".into(),
        Advice::RunTimeout => "--run-timeout gives it longer".into(),
        Advice::ModelBatch => "give --batch as the model's batch axis".into(),
        Advice::GiveSubset => "give --subset to check against one".into(),
        _ => String::new(),
    }
}

/// `MESSAGE (ADVICE)`, or the message alone.
fn with(message: &str, a: Option<Advice>) -> String {
    match a.map(advice).filter(|s| !s.is_empty()) {
        Some(s) => format!("{message}; {s}"),
        None => message.to_string(),
    }
}

/// A library error as the binary prints it: its message and what can be done about it.
pub fn explain(e: &Error) -> String {
    with(&e.to_string(), e.advice())
}

/// The same for an error recorded as text.
pub fn explain_reported(r: &Reported) -> String {
    with(&r.message, r.advice)
}

/// The advice of the library error in an error chain, if it has one.
pub fn advice_in(e: &anyhow::Error) -> Option<String> {
    e.chain()
        .find_map(|c| c.downcast_ref::<Error>())
        .and_then(Error::advice)
        .map(advice)
        .filter(|s| !s.is_empty())
}

/// How a command's range image was chosen, in flags.
pub fn how(h: &How) -> String {
    match h {
        How::DatasetPreset(k) => format!("the {} preset", k.name()),
        How::Recorded(d) => format!("the sensor mix.jsonl records: {d}"),
        How::Given(d) => format!("--sensor {d}"),
        How::Surveyed(d) => format!("--sensor auto: {d}"),
        How::NoBeamCount(p) => {
            format!("the {p} preset (--sensor auto found no beam count; give --sensor)")
        }
        other => other.to_string(),
    }
}

/// Warns where the sensor given contradicts the scans' ring column
/// ([`lasermix::input::sensor::Decided::disagreements`]).
pub fn warn_sensor(p: &super::Printer, decided: &lasermix::input::sensor::Decided) {
    for d in decided.disagreements() {
        p.warn(format!("--sensor: {d}"));
    }
}
