//! Label maps: raw dataset ids to training classes (0 = ignore, 1..C), their names and colours,
//! for SemanticKITTI (and ScribbleKITTI), nuScenes-lidarseg, and any `semantic-kitti.yaml`-style file.
//! An unknown raw id is an error, never silently a class.

use crate::core::error::{Error, Result};
use std::collections::BTreeMap;
use std::path::Path;

/// How class indices are written: lasermix's default (0 = ignore, classes 1..C) or
/// mmdet3d's (classes 0..C-1, ignore = C).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum ClassIndexing {
    /// 0 = ignore, classes 1..C
    #[default]
    Ignore0,
    /// classes 0..C-1, ignore = C
    Mmdet3d,
}

/// The file in which a KITTI-layout root may carry its own label map (lasermix writes one next to
/// mixed scans, so that nuScenes fine ids read back under their own names).
pub const OWN_CONFIG: &str = "lasermix-labels.yaml";

/// The largest raw semantic id a label configuration may name: 65535. Both datasets' label files
/// hold 16-bit semantic ids (the low half of a SemanticKITTI `.label` word, a byte in nuScenes),
/// so a larger id can never occur; refusing it bounds the lookup table at 64 Ki entries.
pub const MAX_RAW_ID: u32 = u16::MAX as u32;
/// The largest class index: 255 (classes are stored as bytes).
pub const MAX_CLASS: u32 = u8::MAX as u32;

/// A label map: raw semantic ids to training classes, the names of both, and each raw id's colour.
#[derive(Clone, Debug)]
pub struct LabelMap {
    /// `semantickitti`, `nuscenes`, or the configuration file's stem (named in errors)
    pub name: String,
    /// raw semantic id -> class (0 = ignore)
    pub learning_map: BTreeMap<u32, u8>,
    /// class -> raw id
    pub learning_map_inv: Vec<u32>,
    /// class names; index 0 is the ignore class
    pub class_names: Vec<String>,
    /// name per raw id
    pub raw_names: BTreeMap<u32, String>,
    /// RGB colour per raw id
    pub raw_colors: BTreeMap<u32, [u8; 3]>,
    lut: Vec<i16>,
}

/// SemanticKITTI: raw id, name, class, colour (BGR as in semantic-kitti-api's config).
const SEMANTIC_KITTI: &[(u32, &str, u8, [u8; 3])] = &[
    (0, "unlabeled", 0, [0, 0, 0]),
    (1, "outlier", 0, [0, 0, 255]),
    (10, "car", 1, [245, 150, 100]),
    (11, "bicycle", 2, [245, 230, 100]),
    (13, "bus", 5, [250, 80, 100]),
    (15, "motorcycle", 3, [150, 60, 30]),
    (16, "on-rails", 5, [255, 0, 0]),
    (18, "truck", 4, [180, 30, 80]),
    (20, "other-vehicle", 5, [255, 0, 0]),
    (30, "person", 6, [30, 30, 255]),
    (31, "bicyclist", 7, [200, 40, 255]),
    (32, "motorcyclist", 8, [90, 30, 150]),
    (40, "road", 9, [255, 0, 255]),
    (44, "parking", 10, [255, 150, 255]),
    (48, "sidewalk", 11, [75, 0, 75]),
    (49, "other-ground", 12, [75, 0, 175]),
    (50, "building", 13, [0, 200, 255]),
    (51, "fence", 14, [50, 120, 255]),
    (52, "other-structure", 0, [0, 150, 255]),
    (60, "lane-marking", 9, [170, 255, 150]),
    (70, "vegetation", 15, [0, 175, 0]),
    (71, "trunk", 16, [0, 60, 135]),
    (72, "terrain", 17, [80, 240, 150]),
    (80, "pole", 18, [150, 240, 255]),
    (81, "traffic-sign", 19, [0, 0, 255]),
    (99, "other-object", 0, [255, 255, 50]),
    (252, "moving-car", 1, [245, 150, 100]),
    (253, "moving-bicyclist", 7, [200, 40, 255]),
    (254, "moving-person", 6, [30, 30, 255]),
    (255, "moving-motorcyclist", 8, [90, 30, 150]),
    (256, "moving-on-rails", 5, [255, 0, 0]),
    (257, "moving-bus", 5, [250, 80, 100]),
    (258, "moving-truck", 4, [180, 30, 80]),
    (259, "moving-other-vehicle", 5, [255, 0, 0]),
];
const SEMANTIC_KITTI_CLASSES: [u32; 20] = [
    0, 10, 11, 15, 18, 20, 30, 31, 32, 40, 44, 48, 49, 50, 51, 70, 71, 72, 80, 81,
];

/// nuScenes-lidarseg: fine index (category.json `index`), name, challenge class (devkit mapping).
pub const NUSCENES_FINE: &[(u32, &str, u8)] = &[
    (0, "noise", 0),
    (1, "animal", 0),
    (2, "human.pedestrian.adult", 7),
    (3, "human.pedestrian.child", 7),
    (4, "human.pedestrian.construction_worker", 7),
    (5, "human.pedestrian.personal_mobility", 0),
    (6, "human.pedestrian.police_officer", 7),
    (7, "human.pedestrian.stroller", 0),
    (8, "human.pedestrian.wheelchair", 0),
    (9, "movable_object.barrier", 1),
    (10, "movable_object.debris", 0),
    (11, "movable_object.pushable_pullable", 0),
    (12, "movable_object.trafficcone", 8),
    (13, "static_object.bicycle_rack", 0),
    (14, "vehicle.bicycle", 2),
    (15, "vehicle.bus.bendy", 3),
    (16, "vehicle.bus.rigid", 3),
    (17, "vehicle.car", 4),
    (18, "vehicle.construction", 5),
    (19, "vehicle.emergency.ambulance", 0),
    (20, "vehicle.emergency.police", 0),
    (21, "vehicle.motorcycle", 6),
    (22, "vehicle.trailer", 9),
    (23, "vehicle.truck", 10),
    (24, "flat.driveable_surface", 11),
    (25, "flat.other", 12),
    (26, "flat.sidewalk", 13),
    (27, "flat.terrain", 14),
    (28, "static.manmade", 15),
    (29, "static.other", 0),
    (30, "static.vegetation", 16),
    (31, "vehicle.ego", 0),
];
/// The SemanticKITTI raw id that each nuScenes-lidarseg fine class is written as under
/// `mix --label-space semantickitti` (docs/mixing.md, "Label space"): a class with a sound
/// SemanticKITTI counterpart gets that class's id (car 10, bicycle 11, motorcycle 15, truck 18,
/// bus 13 and the other vehicles 20 — both SemanticKITTI class 5 other-vehicle —, person 30, road 40,
/// other-ground 49, sidewalk 48, terrain 72, vegetation 70); every other class goes to an id that
/// SemanticKITTI's learning map ignores (noise 1 outlier, ego 0 unlabeled, static.manmade 52
/// other-structure, the rest 99 other-object). So a point that nuScenes ignores is ignored in
/// SemanticKITTI too, and barrier, traffic_cone and manmade — which have no one SemanticKITTI class
/// (manmade spans building, fence, pole and traffic-sign) — become ignore.
pub const NUSCENES_TO_SEMANTICKITTI: [(u32, u32); 32] = [
    (0, 1),   // noise -> outlier
    (1, 99),  // animal -> other-object
    (2, 30),  // human.pedestrian.adult -> person
    (3, 30),  // human.pedestrian.child -> person
    (4, 30),  // human.pedestrian.construction_worker -> person
    (5, 99),  // human.pedestrian.personal_mobility (ignored by nuScenes) -> other-object
    (6, 30),  // human.pedestrian.police_officer -> person
    (7, 99),  // human.pedestrian.stroller -> other-object
    (8, 99),  // human.pedestrian.wheelchair -> other-object
    (9, 99),  // movable_object.barrier: no SemanticKITTI class -> other-object
    (10, 99), // movable_object.debris -> other-object
    (11, 99), // movable_object.pushable_pullable -> other-object
    (12, 99), // movable_object.trafficcone: no SemanticKITTI class -> other-object
    (13, 99), // static_object.bicycle_rack -> other-object
    (14, 11), // vehicle.bicycle -> bicycle
    (15, 13), // vehicle.bus.bendy -> bus (class other-vehicle)
    (16, 13), // vehicle.bus.rigid -> bus (class other-vehicle)
    (17, 10), // vehicle.car -> car
    (18, 20), // vehicle.construction -> other-vehicle
    (19, 99), // vehicle.emergency.ambulance (ignored by nuScenes) -> other-object
    (20, 99), // vehicle.emergency.police (ignored by nuScenes) -> other-object
    (21, 15), // vehicle.motorcycle -> motorcycle
    (22, 20), // vehicle.trailer -> other-vehicle
    (23, 18), // vehicle.truck -> truck
    (24, 40), // flat.driveable_surface -> road
    (25, 49), // flat.other -> other-ground
    (26, 48), // flat.sidewalk -> sidewalk
    (27, 72), // flat.terrain -> terrain
    (28, 52), // static.manmade: no one SemanticKITTI class -> other-structure (ignored)
    (29, 99), // static.other -> other-object
    (30, 70), // static.vegetation -> vegetation
    (31, 0),  // vehicle.ego -> unlabeled
];

/// The SemanticKITTI raw id of a nuScenes fine class ([`NUSCENES_TO_SEMANTICKITTI`]), or None
/// for an id above 31.
pub fn nuscenes_to_semantickitti(fine: u32) -> Option<u32> {
    NUSCENES_TO_SEMANTICKITTI.get(fine as usize).map(|&(f, k)| {
        debug_assert_eq!(f, fine);
        k
    })
}

const NUSCENES_CLASSES: [&str; 17] = [
    "ignore",
    "barrier",
    "bicycle",
    "bus",
    "car",
    "construction_vehicle",
    "motorcycle",
    "pedestrian",
    "traffic_cone",
    "trailer",
    "truck",
    "driveable_surface",
    "other_flat",
    "sidewalk",
    "terrain",
    "manmade",
    "vegetation",
];
/// RGB colour per nuScenes challenge class (lasermix's own palette, close to the KITTI one).
const NUSCENES_CLASS_RGB: [[u8; 3]; 17] = [
    [0, 0, 0],
    [255, 120, 50],
    [255, 192, 203],
    [255, 255, 0],
    [0, 150, 245],
    [0, 255, 255],
    [200, 180, 0],
    [255, 0, 0],
    [255, 240, 150],
    [135, 60, 0],
    [160, 32, 240],
    [255, 0, 255],
    [139, 137, 137],
    [75, 0, 75],
    [150, 240, 80],
    [230, 230, 250],
    [0, 175, 0],
];

/// The sections of a label configuration that lasermix reads (others, like `content` and
/// `split`, are ignored); a section given as `null` or left empty is an empty map.
#[derive(serde::Deserialize)]
struct LabelConfig {
    #[serde(default, deserialize_with = "present")]
    labels: Option<Pairs>,
    #[serde(default, deserialize_with = "present")]
    color_map: Option<Pairs>,
    #[serde(default, deserialize_with = "present")]
    learning_map: Option<Pairs>,
    #[serde(default, deserialize_with = "present")]
    learning_map_inv: Option<Pairs>,
    /// lasermix's own: class → name, where a class's name is not its `learning_map_inv` id's
    #[serde(default, deserialize_with = "present")]
    class_names: Option<Pairs>,
}

fn present<'de, D: serde::Deserializer<'de>>(d: D) -> std::result::Result<Option<Pairs>, D::Error> {
    Ok(Some(
        <Option<Pairs> as serde::Deserialize>::deserialize(d)?.unwrap_or_default(),
    ))
}

/// A map's entries in the order written, repeated keys included (the later one wins when the
/// table is built, after every entry has been range-checked).
#[derive(Clone, Default)]
struct Pairs(Vec<(serde_norway::Value, serde_norway::Value)>);

impl<'de> serde::Deserialize<'de> for Pairs {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> std::result::Result<Self, D::Error> {
        struct V;
        impl<'de> serde::de::Visitor<'de> for V {
            type Value = Pairs;
            fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
                f.write_str("a mapping")
            }
            fn visit_map<A: serde::de::MapAccess<'de>>(
                self,
                mut m: A,
            ) -> std::result::Result<Pairs, A::Error> {
                let mut v = Vec::new();
                while let Some(pair) = m.next_entry()? {
                    v.push(pair);
                }
                Ok(Pairs(v))
            }
        }
        d.deserialize_map(V)
    }
}

/// A YAML scalar as text: strings as they are, numbers and booleans as written.
fn yaml_text(v: &serde_norway::Value) -> String {
    match v {
        serde_norway::Value::String(s) => s.clone(),
        serde_norway::Value::Null => String::new(),
        serde_norway::Value::Bool(b) => b.to_string(),
        serde_norway::Value::Number(n) => n.to_string(),
        _ => "(not a scalar)".into(),
    }
}

impl LabelMap {
    fn build(
        name: &str,
        learning_map: BTreeMap<u32, u8>,
        learning_map_inv: Vec<u32>,
        class_names: Vec<String>,
        raw_names: BTreeMap<u32, String>,
        raw_colors: BTreeMap<u32, [u8; 3]>,
    ) -> Self {
        let max = learning_map.keys().copied().max().unwrap_or(0) as usize;
        let mut lut = vec![-1i16; max + 1];
        for (&raw, &c) in &learning_map {
            lut[raw as usize] = c as i16;
        }
        LabelMap {
            name: name.into(),
            learning_map,
            learning_map_inv,
            class_names,
            raw_names,
            raw_colors,
            lut,
        }
    }

    /// The built-in SemanticKITTI map (also used by ScribbleKITTI, whose 0 means "no scribble").
    pub fn semantickitti() -> Self {
        let mut lm = BTreeMap::new();
        let mut names = BTreeMap::new();
        let mut colors = BTreeMap::new();
        for &(raw, name, class, bgr) in SEMANTIC_KITTI {
            lm.insert(raw, class);
            names.insert(raw, name.to_string());
            colors.insert(raw, [bgr[2], bgr[1], bgr[0]]);
        }
        let class_names = SEMANTIC_KITTI_CLASSES
            .iter()
            .map(|r| names[r].clone())
            .collect();
        Self::build(
            "semantickitti",
            lm,
            SEMANTIC_KITTI_CLASSES.to_vec(),
            class_names,
            names,
            colors,
        )
    }

    /// The built-in nuScenes-lidarseg map: 32 fine classes to the devkit's 16 challenge classes.
    pub fn nuscenes() -> Self {
        let mut lm = BTreeMap::new();
        let mut names = BTreeMap::new();
        let mut colors = BTreeMap::new();
        let mut inv = vec![0u32; NUSCENES_CLASSES.len()];
        for &(raw, name, class) in NUSCENES_FINE {
            lm.insert(raw, class);
            names.insert(raw, name.to_string());
            colors.insert(raw, NUSCENES_CLASS_RGB[class as usize]);
            if class > 0 && inv[class as usize] == 0 {
                inv[class as usize] = raw;
            }
        }
        let class_names = NUSCENES_CLASSES.iter().map(|s| s.to_string()).collect();
        Self::build("nuscenes", lm, inv, class_names, names, colors)
    }

    /// Reads a label configuration in the format of semantic-kitti-api's `semantic-kitti.yaml`
    /// (sections `labels`, `color_map` in BGR, `learning_map`, `learning_map_inv`): a regular file
    /// of at most [`MAX_LABEL_CONFIG_BYTES`](crate::input::formats::MAX_LABEL_CONFIG_BYTES), raw ids at
    /// most [`MAX_RAW_ID`], classes at most [`MAX_CLASS`].
    pub fn from_yaml(path: &Path) -> Result<Self> {
        let bytes = crate::input::formats::read_regular(
            path,
            crate::input::formats::MAX_LABEL_CONFIG_BYTES,
            "a label configuration",
        )?;
        let text = String::from_utf8(bytes).map_err(|_| Error::invalid(path, "not UTF-8 text"))?;
        let doc: LabelConfig =
            serde_norway::from_str(&text).map_err(|e| Error::invalid(path, e.to_string()))?;
        // Keys and numbers are read as written, as u64 at most: a number is range-checked before
        // anything is sized by it.
        let num = |v: &serde_norway::Value, what: &str, max: u32| -> Result<u32> {
            let n = match v {
                serde_norway::Value::Number(n) => n.as_u64(),
                serde_norway::Value::String(s) => s.trim().parse::<u64>().ok(),
                _ => None,
            }
            .ok_or_else(|| Error::invalid(path, format!("not a number: {}", yaml_text(v))))?;
            if n > max as u64 {
                return Err(Error::invalid(
                    path,
                    format!("{what} {n} is above {max}, the largest there can be"),
                ));
            }
            Ok(n as u32)
        };
        let raw_id = |v: &serde_norway::Value| num(v, "raw label id", MAX_RAW_ID);
        let class_id = |v: &serde_norway::Value| num(v, "class", MAX_CLASS);
        let empty = Pairs::default();
        let section = |sec: &'_ Option<Pairs>, name: &str, required: bool| match sec {
            Some(p) => Ok(p.0.clone()),
            None if required => Err(Error::invalid(path, format!("no `{name}` section"))),
            None => Ok(empty.0.clone()),
        };
        let mut lm = BTreeMap::new();
        for (k, v) in &section(&doc.learning_map, "learning_map", true)? {
            lm.insert(raw_id(k)?, class_id(v)? as u8);
        }
        let mut inv_pairs = BTreeMap::new();
        for (k, v) in &section(&doc.learning_map_inv, "learning_map_inv", true)? {
            inv_pairs.insert(class_id(k)?, raw_id(v)?);
        }
        let classes = inv_pairs.keys().max().map_or(0, |m| *m as usize + 1);
        // every class a raw id maps to is one of the classes learning_map_inv names: the class
        // count, the tables and the scores are sized by it
        if let Some((raw, c)) = lm.iter().find(|(_, &c)| c as usize >= classes) {
            return Err(Error::invalid(
                path,
                match classes {
                    0 => format!("learning_map maps raw id {raw} to class {c}, but learning_map_inv names no class"),
                    _ => format!(
                        "learning_map maps raw id {raw} to class {c}, but learning_map_inv names \
                         classes 0 to {} only",
                        classes - 1
                    ),
                },
            ));
        }
        let mut inv = vec![0u32; classes];
        for (c, r) in inv_pairs {
            inv[c as usize] = r;
        }
        let mut names = BTreeMap::new();
        for (k, v) in &section(&doc.labels, "labels", false)? {
            let name = match v {
                serde_norway::Value::Mapping(_)
                | serde_norway::Value::Sequence(_)
                | serde_norway::Value::Tagged(_) => {
                    return Err(Error::invalid(path, "expected a scalar"))
                }
                v => yaml_text(v),
            };
            names.insert(raw_id(k)?, name);
        }
        let mut colors = BTreeMap::new();
        for (k, v) in &section(&doc.color_map, "color_map", false)? {
            if let serde_norway::Value::Sequence(l) = v {
                if l.len() == 3 {
                    let c: Vec<u8> = l
                        .iter()
                        .map(|x| x.as_u64().and_then(|n| u8::try_from(n).ok()).unwrap_or(0))
                        .collect();
                    colors.insert(raw_id(k)?, [c[2], c[1], c[0]]);
                }
            }
        }
        let mut class_names: Vec<String> = inv
            .iter()
            .map(|r| {
                names
                    .get(r)
                    .cloned()
                    .unwrap_or_else(|| format!("class-{r}"))
            })
            .collect();
        for (k, v) in &section(&doc.class_names, "class_names", false)? {
            let c = class_id(k)? as usize;
            let slot = class_names.get_mut(c).ok_or_else(|| {
                Error::invalid(
                    path,
                    format!("class_names names class {c}, but learning_map_inv has no class {c}"),
                )
            })?;
            *slot = match v {
                serde_norway::Value::Mapping(_)
                | serde_norway::Value::Sequence(_)
                | serde_norway::Value::Tagged(_) => {
                    return Err(Error::invalid(path, "class_names: expected a scalar"))
                }
                v => yaml_text(v),
            };
        }
        let name = path
            .file_stem()
            .map_or("custom".into(), |s| s.to_string_lossy().into_owned());
        Ok(Self::build(&name, lm, inv, class_names, names, colors))
    }

    /// Number of classes C, not counting the ignore class.
    pub fn num_classes(&self) -> usize {
        self.class_names.len().saturating_sub(1)
    }

    /// The class of a raw semantic id, or None when the id is unknown.
    #[inline]
    pub fn class_of(&self, raw_semantic: u32) -> Option<u8> {
        match self.lut.get(raw_semantic as usize) {
            Some(&c) if c >= 0 => Some(c as u8),
            _ => None,
        }
    }

    /// Maps raw stored labels (semantic in the low 16 bits) to class indices; the first unknown id
    /// is an error naming `path`.
    pub fn map_labels(&self, raw: &[u32], path: &Path, indexing: ClassIndexing) -> Result<Vec<u8>> {
        raw.iter()
            .map(|&r| {
                let id = crate::core::scan::semantic(r);
                self.class_of(id)
                    .map(|c| self.index(c, indexing))
                    .ok_or_else(|| Error::UnknownLabel {
                        path: path.to_path_buf(),
                        id,
                        map: self.name.clone(),
                    })
            })
            .collect()
    }

    /// Checks that every raw id is known.
    pub fn check(&self, raw: &[u32], path: &Path) -> Result<()> {
        match raw
            .iter()
            .map(|&r| crate::core::scan::semantic(r))
            .find(|&id| self.class_of(id).is_none())
        {
            Some(id) => Err(Error::UnknownLabel {
                path: path.to_path_buf(),
                id,
                map: self.name.clone(),
            }),
            None => Ok(()),
        }
    }

    /// A class (0 = ignore) written under `indexing`.
    #[inline]
    pub fn index(&self, class: u8, indexing: ClassIndexing) -> u8 {
        match indexing {
            ClassIndexing::Ignore0 => class,
            ClassIndexing::Mmdet3d if class == 0 => self.num_classes() as u8,
            ClassIndexing::Mmdet3d => class - 1,
        }
    }

    /// RGB colour of a class (that of its raw id in `learning_map_inv`).
    pub fn class_color(&self, class: u8) -> [u8; 3] {
        self.learning_map_inv
            .get(class as usize)
            .and_then(|r| self.raw_colors.get(r))
            .copied()
            .unwrap_or([0, 0, 0])
    }

    /// The map in the format of `semantic-kitti.yaml` (colours as BGR), readable by [`Self::from_yaml`]:
    /// `labels`, `color_map`, `learning_map`, `learning_map_inv` and `learning_ignore` (class 0
    /// ignored, no other), every section of the label map that semantic-kitti-api's
    /// `evaluate_semantics.py` and RangeNet++-style loaders read (`split` and `content` describe a
    /// dataset, not the map: their writers add them).
    pub fn to_yaml(&self) -> String {
        let name: String = self
            .name
            .chars()
            .map(|c| if c.is_control() { '?' } else { c })
            .collect();
        let mut y = format!("# label map {name}, written by lasermix\nlabels:\n");
        // a JSON string is a YAML double-quoted scalar: quotes, backslashes and control
        // characters escaped, anything else as it is (a String always serialises)
        let quote = |n: &String| serde_json::Value::String(n.clone()).to_string();
        for (id, n) in &self.raw_names {
            let quoted = quote(n);
            y.push_str(&format!("  {id}: {quoted}\n"));
        }
        y.push_str("color_map: # bgr\n");
        for (id, c) in &self.raw_colors {
            y.push_str(&format!("  {id}: [{}, {}, {}]\n", c[2], c[1], c[0]));
        }
        y.push_str("learning_map:\n");
        for (id, c) in &self.learning_map {
            y.push_str(&format!("  {id}: {c}\n"));
        }
        y.push_str("learning_map_inv:\n");
        for (c, id) in self.learning_map_inv.iter().enumerate() {
            y.push_str(&format!("  {c}: {id}\n"));
        }
        // which classes the scores leave out (evaluate_semantics.py's `ignore`, RangeNet++'s
        // loss weights): the ignore class alone
        y.push_str("learning_ignore:\n");
        for c in 0..self.learning_map_inv.len() {
            y.push_str(&format!("  {c}: {}\n", c == 0));
        }
        // semantic-kitti-api names class c after its raw id learning_map_inv[c]: where that is
        // not the class's name (nuScenes' bus is the class of vehicle.bus.bendy and .rigid), the
        // names are written too, for lasermix's reader
        let named_by_inv = |c: usize| {
            let raw = self.learning_map_inv.get(c);
            raw.and_then(|r| self.raw_names.get(r)) == self.class_names.get(c)
        };
        if !(0..self.class_names.len()).all(named_by_inv) {
            y.push_str("class_names: # lasermix's: class -> name\n");
            for (c, n) in self.class_names.iter().enumerate() {
                let quoted = quote(n);
                y.push_str(&format!("  {c}: {quoted}\n"));
            }
        }
        y
    }

    /// The name of a raw id, `?` where the map names none.
    pub fn raw_name(&self, raw: u32) -> String {
        self.raw_names
            .get(&raw)
            .cloned()
            .unwrap_or_else(|| "?".into())
    }
}

/// The `content` section of a label configuration: for each raw id of `ids`, its share of the
/// points counted in `counts` (exact integer counts, so shards' counts summed give the same text).
pub fn content_yaml(ids: impl IntoIterator<Item = u32>, counts: &BTreeMap<u32, u64>) -> String {
    let total: u64 = counts.values().sum();
    let mut y = String::from("content: # share of the points written, by raw id\n");
    for id in ids {
        let n = counts.get(&id).copied().unwrap_or(0);
        let share = if total == 0 {
            0.0
        } else {
            n as f64 / total as f64
        };
        y.push_str(&format!("  {id}: {share:?}\n"));
    }
    y
}

#[cfg(test)]
mod tests {
    use super::*;
    #[test]
    fn builtin_maps_have_their_class_counts_and_reject_unknown_ids() {
        let k = LabelMap::semantickitti();
        assert_eq!(k.num_classes(), 19);
        assert_eq!(k.class_of(252), Some(1));
        assert_eq!(k.class_of(52), Some(0));
        assert_eq!(k.class_of(2), None);
        assert_eq!(k.index(0, ClassIndexing::Mmdet3d), 19);
        assert_eq!(k.index(1, ClassIndexing::Mmdet3d), 0);
        let err = k
            .map_labels(&[10, 7], Path::new("a.label"), ClassIndexing::Ignore0)
            .unwrap_err();
        assert!(
            err.to_string().contains("unknown raw label id 7")
                && err.to_string().contains("a.label")
        );
        let n = LabelMap::nuscenes();
        assert_eq!(n.num_classes(), 16);
        assert_eq!(n.class_of(17), Some(4));
        assert_eq!(n.class_of(31), Some(0));
        assert_eq!(n.class_of(32), None);
        assert_eq!(n.class_names[16], "vegetation");
    }
    #[test]
    fn every_nuscenes_class_has_a_semantickitti_id_with_the_stated_class() {
        let (n, k) = (LabelMap::nuscenes(), LabelMap::semantickitti());
        for &(fine, _, class) in NUSCENES_FINE {
            let raw = nuscenes_to_semantickitti(fine).unwrap();
            let kc = k.class_of(raw).unwrap();
            // nuScenes' ignore stays ignored
            if class == 0 {
                assert_eq!(kc, 0, "fine {fine}");
            }
            // the stated counterparts (semantic-kitti-api's semantic-kitti.yaml class names)
            let want = match n.class_names[class as usize].as_str() {
                "car" => "car",
                "bicycle" => "bicycle",
                "motorcycle" => "motorcycle",
                "truck" => "truck",
                "bus" | "construction_vehicle" | "trailer" => "other-vehicle",
                "pedestrian" => "person",
                "driveable_surface" => "road",
                "other_flat" => "other-ground",
                "sidewalk" => "sidewalk",
                "terrain" => "terrain",
                "vegetation" => "vegetation",
                _ => "unlabeled",
            };
            assert_eq!(k.class_names[kc as usize], want, "fine {fine}");
        }
        assert_eq!(nuscenes_to_semantickitti(32), None);
    }
    #[test]
    fn class_names_name_classes_of_the_map_only() {
        let dir = std::env::temp_dir().join(format!("lasermix-names-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let base = "labels: {0: unlabeled, 10: vehicle.car}\nlearning_map: {0: 0, 10: 1}\nlearning_map_inv: {0: 0, 1: 10}\n";
        let p = dir.join("named.yaml");
        std::fs::write(&p, format!("{base}class_names: {{1: car}}\n")).unwrap();
        let m = LabelMap::from_yaml(&p).unwrap();
        assert_eq!(m.class_names, ["unlabeled", "car"]);
        std::fs::write(&p, format!("{base}class_names: {{2: truck}}\n")).unwrap();
        let e = LabelMap::from_yaml(&p).unwrap_err().to_string();
        assert!(e.contains("class_names names class 2"), "{e}");
        std::fs::remove_dir_all(dir).unwrap();
    }
    #[test]
    fn yaml_round_trip() {
        let dir = std::env::temp_dir().join(format!("lasermix-yaml-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        for m in [LabelMap::semantickitti(), LabelMap::nuscenes()] {
            let p = dir.join(format!("{}.yaml", m.name));
            std::fs::write(&p, m.to_yaml()).unwrap();
            let back = LabelMap::from_yaml(&p).unwrap();
            assert_eq!(back.learning_map, m.learning_map);
            assert_eq!(back.learning_map_inv, m.learning_map_inv);
            assert_eq!(back.raw_names, m.raw_names);
            assert_eq!(back.raw_colors, m.raw_colors);
            assert_eq!(back.class_names, m.class_names);
        }
        std::fs::remove_dir_all(dir).unwrap();
    }
}
