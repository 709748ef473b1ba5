//! Outputs kept apart from inputs: [`resolve`] resolves a path's symlinks (the part that exists),
//! and [`check_disjoint`] refuses an output folder that equals, contains or lies inside one of the
//! command's inputs, so that no input is overwritten.

use crate::core::error::{Advice, Error, Result};
use std::path::{Component, Path, PathBuf};

/// `path` with symlinks resolved: its deepest existing ancestor canonicalised, the rest appended
/// (`.` dropped, `..` taken lexically).
pub fn resolve(path: &Path) -> Result<PathBuf> {
    let abs = if path.is_absolute() {
        path.to_path_buf()
    } else {
        std::env::current_dir()
            .map_err(|e| Error::io(path, e))?
            .join(path)
    };
    let mut probe = abs.as_path();
    let mut rest = Vec::new();
    let mut base = loop {
        match probe.canonicalize() {
            Ok(c) => break c,
            Err(_) => match (probe.parent(), probe.components().next_back()) {
                (Some(parent), Some(last)) => {
                    rest.push(last.as_os_str().to_owned());
                    probe = parent;
                }
                _ => return Err(Error::invalid(path, "cannot resolve this path")),
            },
        }
    };
    for part in rest.iter().rev() {
        match Path::new(part).components().next() {
            Some(Component::ParentDir) => {
                base.pop();
            }
            Some(Component::CurDir) | None => {}
            _ => base.push(part),
        }
    }
    Ok(base)
}

/// Refuses an output `out` that equals, contains or lies inside one of `inputs` (symlinks
/// resolved); the message names both paths.
pub fn check_disjoint(out: &Path, inputs: &[&Path]) -> Result<()> {
    let o = resolve(out)?;
    for input in inputs {
        let i = resolve(input)?;
        let how = if o == i {
            "is"
        } else if o.starts_with(&i) {
            "lies inside"
        } else if i.starts_with(&o) {
            "contains"
        } else {
            continue;
        };
        return Err(Error::advised(
            out,
            format!(
                "the output {how} the input {}; writing there would overwrite it",
                input.display()
            ),
            Advice::OutsideInputs,
        ));
    }
    Ok(())
}
