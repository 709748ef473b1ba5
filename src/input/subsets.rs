//! The standard subsets of each dataset: SemanticKITTI's train / val / test sequences and the
//! nuScenes devkit's train / val / test scenes (and mini_train / mini_val for v1.0-mini).

/// Which standard subset a sequence or scene belongs to.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Subset {
    /// the training split (nuScenes v1.0-mini: mini_train)
    Train,
    /// the validation split (nuScenes v1.0-mini: mini_val)
    Val,
    /// the test split (SemanticKITTI sequences 11–21, nuScenes test scenes)
    Test,
    /// in no standard split (MCAP recordings, single files, unknown sequences or scenes)
    Other,
}

impl Subset {
    /// The lowercase name: `train`, `val`, `test` or `other`.
    pub fn name(self) -> &'static str {
        match self {
            Subset::Train => "train",
            Subset::Val => "val",
            Subset::Test => "test",
            Subset::Other => "other",
        }
    }
}

/// SemanticKITTI: train 00–07, 09, 10; val 08; test 11–21.
pub fn kitti_subset(sequence: &str) -> Subset {
    match sequence.parse::<u32>() {
        Ok(0..=7 | 9 | 10) => Subset::Train,
        Ok(8) => Subset::Val,
        Ok(11..=21) => Subset::Test,
        _ => Subset::Other,
    }
}

/// The nuScenes devkit's scene splits (`nuscenes/utils/splits.py`), as ranges of scene numbers.
const NUSCENES_TRAIN: &str = "1-2,4-11,19-34,41-76,120-135,138-139,149-152,154-155,157-168,170-185,187-188,190-196,199-200,202-204,206-214,218-220,222,224-264,283-306,315-318,321,323-324,328,347-386,388-403,405-408,410-459,461-465,467-469,471-472,474-480,499-502,504-515,517-518,525-539,541-546,566,568,570-578,580,582-600,639-679,681,683-689,695-698,700-701,703-719,726-728,730-731,733-741,744,746-747,749-752,757-765,767-769,786-787,789-792,803-806,808-813,815-817,819-822,847-856,858,860-866,868-873,875-878,880,882-903,945,947,949,952-953,955-961,975-984,988-992,994-1025,1044-1058,1074-1102,1104-1110";
const NUSCENES_VAL: &str = "3,12-18,35-36,38-39,92-110,221,268-278,329-332,344-346,519-524,552-565,625-627,629-630,632-638,770-771,775,777-778,780-784,794-800,802,904-917,919-931,962-963,966-969,971-972,1059-1073";
const NUSCENES_TEST: &str = "77-91,111-119,140,142-148,265-266,279-282,307-314,333-343,481-498,547-551,601-604,606-624,827-831,833-842,844-846,932-933,935-943,1026-1043";
const NUSCENES_MINI_TRAIN: &str = "61,553,655,757,796,1077,1094,1100";
const NUSCENES_MINI_VAL: &str = "103,916";

fn in_ranges(ranges: &str, n: u32) -> bool {
    ranges.split(',').any(|r| match r.split_once('-') {
        Some((a, b)) => {
            a.parse::<u32>().is_ok_and(|a| a <= n) && b.parse::<u32>().is_ok_and(|b| n <= b)
        }
        None => r.parse::<u32>() == Ok(n),
    })
}

/// Scene numbers listed by a range string, in order.
pub fn expand(ranges: &str) -> Vec<u32> {
    let mut out = Vec::new();
    for r in ranges.split(',') {
        match r.split_once('-') {
            Some((a, b)) => {
                out.extend(a.parse::<u32>().unwrap_or(1)..=b.parse::<u32>().unwrap_or(0))
            }
            None => out.extend(r.parse::<u32>()),
        }
    }
    out
}

/// The devkit's train scene numbers (700).
pub fn nuscenes_train_scenes() -> Vec<u32> {
    expand(NUSCENES_TRAIN)
}
/// The devkit's val scene numbers (150).
pub fn nuscenes_val_scenes() -> Vec<u32> {
    expand(NUSCENES_VAL)
}

/// The subset of a nuScenes scene name (`scene-0001`); `mini` selects the mini splits.
pub fn nuscenes_subset(scene_name: &str, mini: bool) -> Subset {
    let Some(n) = scene_name
        .strip_prefix("scene-")
        .and_then(|s| s.parse::<u32>().ok())
    else {
        return Subset::Other;
    };
    let (train, val, test) = if mini {
        (NUSCENES_MINI_TRAIN, NUSCENES_MINI_VAL, "")
    } else {
        (NUSCENES_TRAIN, NUSCENES_VAL, NUSCENES_TEST)
    };
    if in_ranges(train, n) {
        Subset::Train
    } else if in_ranges(val, n) {
        Subset::Val
    } else if !test.is_empty() && in_ranges(test, n) {
        Subset::Test
    } else {
        Subset::Other
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    #[test]
    fn devkit_split_sizes_and_members() {
        // nuScenes devkit splits.py: 700 train, 150 val, 150 test scenes.
        assert_eq!(expand(NUSCENES_TRAIN).len(), 700);
        assert_eq!(expand(NUSCENES_VAL).len(), 150);
        assert_eq!(expand(NUSCENES_TEST).len(), 150);
        assert_eq!(nuscenes_subset("scene-0001", false), Subset::Train);
        assert_eq!(nuscenes_subset("scene-0003", false), Subset::Val);
        assert_eq!(nuscenes_subset("scene-0077", false), Subset::Test);
        assert_eq!(nuscenes_subset("scene-1103", false), Subset::Other);
        assert_eq!(nuscenes_subset("scene-0103", true), Subset::Val);
        assert_eq!(kitti_subset("08"), Subset::Val);
        assert_eq!(kitti_subset("10"), Subset::Train);
        assert_eq!(kitti_subset("21"), Subset::Test);
    }
}
