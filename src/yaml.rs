//! A reader for the small YAML subset of `semantic-kitti.yaml`-style label configurations:
//! top-level sections holding `key: value` maps or `- item` lists, scalars, quoted strings,
//! `[a, b, c]` lists and `#` comments. Anything beyond that subset is an error with its line number.

use std::collections::BTreeMap;

#[derive(Clone, Debug, PartialEq)]
pub enum Value {
    Scalar(String),
    List(Vec<String>),
}

/// A parsed document: top-level scalars and sections.
#[derive(Clone, Debug, Default)]
pub struct Doc {
    pub scalars: BTreeMap<String, String>,
    pub maps: BTreeMap<String, Vec<(String, Value)>>,
    pub lists: BTreeMap<String, BTreeMap<String, Vec<String>>>,
}

fn strip_comment(line: &str) -> &str {
    let mut in_quote = None;
    for (i, c) in line.char_indices() {
        match (c, in_quote) {
            ('"' | '\'', None) => in_quote = Some(c),
            (q, Some(open)) if q == open => in_quote = None,
            ('#', None) => return &line[..i],
            _ => {}
        }
    }
    line
}

fn unquote(s: &str) -> String {
    let s = s.trim();
    if s.len() >= 2
        && ((s.starts_with('"') && s.ends_with('"')) || (s.starts_with('\'') && s.ends_with('\'')))
    {
        s[1..s.len() - 1].to_string()
    } else {
        s.to_string()
    }
}

fn value(s: &str) -> Value {
    let s = s.trim();
    if s.starts_with('[') && s.ends_with(']') {
        Value::List(
            s[1..s.len() - 1]
                .split(',')
                .map(unquote)
                .filter(|x| !x.is_empty())
                .collect(),
        )
    } else {
        Value::Scalar(unquote(s))
    }
}

/// Parses the text; errors carry the 1-based line number.
pub fn parse(text: &str) -> Result<Doc, String> {
    let mut doc = Doc::default();
    let mut section: Option<String> = None;
    let mut sublist: Option<String> = None;
    for (n, raw) in text.lines().enumerate() {
        let line = strip_comment(raw).trim_end();
        if line.trim().is_empty() || line.trim() == "---" {
            continue;
        }
        let indent = line.len() - line.trim_start().len();
        let body = line.trim();
        let err = |m: &str| format!("line {}: {m}: {raw:?}", n + 1);
        if indent == 0 {
            let (k, v) = body.split_once(':').ok_or_else(|| err("expected `key:`"))?;
            let k = unquote(k);
            sublist = None;
            if v.trim().is_empty() {
                doc.maps.entry(k.clone()).or_default();
                section = Some(k);
            } else {
                doc.scalars.insert(k, unquote(v));
                section = None;
            }
        } else {
            let sec = section
                .clone()
                .ok_or_else(|| err("indented line outside a section"))?;
            if let Some(item) = body
                .strip_prefix("- ")
                .or_else(|| (body == "-").then_some(""))
            {
                let sub = sublist.clone().unwrap_or_default();
                doc.lists
                    .entry(sec)
                    .or_default()
                    .entry(sub)
                    .or_default()
                    .push(unquote(item));
            } else {
                let (k, v) = body
                    .split_once(':')
                    .ok_or_else(|| err("expected `key: value`"))?;
                if v.trim().is_empty() {
                    sublist = Some(unquote(k));
                    doc.lists
                        .entry(sec)
                        .or_default()
                        .entry(unquote(k))
                        .or_default();
                } else {
                    doc.maps
                        .entry(sec)
                        .or_default()
                        .push((unquote(k), value(v)));
                }
            }
        }
    }
    Ok(doc)
}

#[cfg(test)]
mod tests {
    use super::*;
    #[test]
    fn reads_maps_lists_and_comments() {
        let d = parse("name: \"kitti\"\nlabels:\n  0 : \"unlabeled\"  # c\n  10: \"car\"\ncolor_map: # bgr\n  10: [245, 150, 100]\nsplit:\n  train:\n    - 0\n    - 1\n  valid:\n    - 8\n").unwrap();
        assert_eq!(
            doc_get(&d, "labels", "10"),
            Some(Value::Scalar("car".into()))
        );
        assert_eq!(
            doc_get(&d, "color_map", "10"),
            Some(Value::List(vec!["245".into(), "150".into(), "100".into()]))
        );
        assert_eq!(d.lists["split"]["train"], vec!["0", "1"]);
        assert_eq!(d.scalars["name"], "kitti");
        assert!(parse("  orphan: 1\n").is_err());
    }
    fn doc_get(d: &Doc, s: &str, k: &str) -> Option<Value> {
        d.maps
            .get(s)?
            .iter()
            .find(|(kk, _)| kk == k)
            .map(|(_, v)| v.clone())
    }
}
