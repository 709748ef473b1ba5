//! The settings of an evaluation that eval's arguments resolve to, checked before anything is
//! opened: the input channels and their normalisation, and the back-projection rule.

use super::eval_args::{BackprojectArg, EvalArgs, PresetArg};
use lasermix::eval::backproject::{Knn, Rule};
use lasermix::eval::input::{Channel, Normalise, RANGENET_MEAN, RANGENET_STD};
use lasermix::eval::model::Layout;

/// The channels and normalisation the options give (checked before anything is opened).
pub(super) fn normalise(a: &EvalArgs, layout: Option<Layout>) -> anyhow::Result<Normalise> {
    let points = layout == Some(Layout::Points);
    let channels: Vec<Channel> = if a.channels.is_empty() {
        if points {
            vec![Channel::X, Channel::Y, Channel::Z, Channel::Intensity]
        } else {
            lasermix::eval::input::ALL_CHANNELS.to_vec()
        }
    } else {
        a.channels
            .iter()
            .map(|c| {
                Channel::parse(c).ok_or_else(|| {
                    anyhow::anyhow!("--channels: unknown channel {c:?} (range, x, y, z, intensity)")
                })
            })
            .collect::<anyhow::Result<_>>()?
    };
    if channels.is_empty() {
        anyhow::bail!("--channels names no channel");
    }
    let preset = a.preset.unwrap_or(if points {
        PresetArg::None
    } else {
        PresetArg::Rangenet
    });
    let mut norm = match preset {
        PresetArg::None => Normalise::raw(channels.clone()),
        PresetArg::Rangenet => {
            let all = lasermix::eval::input::ALL_CHANNELS;
            let at = |c: &Channel| all.iter().position(|x| x == c).expect("a channel");
            Normalise {
                mean: channels.iter().map(|c| RANGENET_MEAN[at(c)]).collect(),
                std: channels.iter().map(|c| RANGENET_STD[at(c)]).collect(),
                channels: channels.clone(),
            }
        }
    };
    for (what, given, slot) in [
        ("--mean", &a.mean, &mut norm.mean),
        ("--std", &a.std, &mut norm.std),
    ] {
        if given.is_empty() {
            continue;
        }
        if given.len() != channels.len() {
            anyhow::bail!(
                "{what}: {} values for {} channels; give one per channel",
                given.len(),
                channels.len()
            );
        }
        if given.iter().any(|v| !v.is_finite()) {
            anyhow::bail!("{what}: every value must be finite");
        }
        *slot = given.clone();
    }
    if norm.std.contains(&0.0) {
        anyhow::bail!("--std: a standard deviation of 0 divides by zero");
    }
    Ok(norm)
}

/// A channel named twice in --channels is refused (checked before the model is opened).
pub(super) fn check_repeated_channels(a: &EvalArgs) -> anyhow::Result<()> {
    let parsed: Vec<Option<Channel>> = a.channels.iter().map(|c| Channel::parse(c)).collect();
    for (k, c) in parsed.iter().enumerate() {
        if let Some(first) = c.and_then(|c| parsed[..k].iter().position(|x| *x == Some(c))) {
            anyhow::bail!(
                "--channels: {} is named twice (channels {} and {}); name each channel once",
                a.channels[k].trim(),
                first + 1,
                k + 1
            );
        }
    }
    Ok(())
}

pub(super) fn rule(a: &EvalArgs) -> anyhow::Result<Rule> {
    let backproject = a.backproject.unwrap_or(BackprojectArg::Direct);
    if backproject != BackprojectArg::Knn {
        for (given, what) in [
            (a.knn_k.is_some(), "--knn-k"),
            (a.knn_search.is_some(), "--knn-search"),
            (a.knn_sigma.is_some(), "--knn-sigma"),
            (a.knn_cutoff.is_some(), "--knn-cutoff"),
        ] {
            if given {
                anyhow::bail!(
                    "{what} is for --backproject knn (the back-projection is {backproject:?})",
                    backproject = format!("{backproject:?}").to_lowercase()
                );
            }
        }
    }
    let knn = Knn::default();
    let (knn_k, knn_search, knn_sigma, knn_cutoff) = (
        a.knn_k.unwrap_or(knn.k),
        a.knn_search.unwrap_or(knn.search),
        a.knn_sigma.unwrap_or(knn.sigma),
        a.knn_cutoff.unwrap_or(knn.cutoff),
    );
    Ok(match backproject {
        BackprojectArg::Direct => Rule::Direct,
        BackprojectArg::Nla => Rule::Nla,
        BackprojectArg::Knn => {
            if knn_search.is_multiple_of(2) {
                anyhow::bail!("--knn-search {knn_search}: the window side must be odd");
            }
            if knn_k > knn_search * knn_search {
                anyhow::bail!(
                    "--knn-k {knn_k}: more neighbours than the {knn_search}x{knn_search} window holds"
                );
            }
            if !(knn_sigma.is_finite() && knn_sigma > 0.0) {
                anyhow::bail!("--knn-sigma {knn_sigma}: must be a number above 0");
            }
            if !(knn_cutoff.is_finite() && knn_cutoff >= 0.0) {
                anyhow::bail!("--knn-cutoff {knn_cutoff}: must be a number of at least 0");
            }
            Rule::Knn(Knn {
                k: knn_k,
                search: knn_search,
                sigma: knn_sigma,
                cutoff: knn_cutoff,
            })
        }
    })
}
