//! The entropies of a count table, in bits, over labeled points (the ignore row 0 left out):
//! H(Y) of the class totals, H(Y|A) = Σₐ p(a)·H(Y | A = a), and I(Y; A) = H(Y) − H(Y|A).
//! Each is computed in one fixed order from integer counts, so equal counts give equal bits.

use super::counts::Counts;

/// The entropy in bits of a distribution given by counts (0 for an empty one).
pub fn entropy(counts: impl Iterator<Item = u64> + Clone) -> f64 {
    let n: u64 = counts.clone().sum();
    if n == 0 {
        return 0.0;
    }
    let n = n as f64;
    let mut h = 0.0;
    for c in counts.filter(|&c| c > 0) {
        let p = c as f64 / n;
        h -= p * p.log2();
    }
    h
}

/// H(Y), H(Y|A) and I(Y; A) of a table.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct Entropies {
    /// H(Y): the entropy of the class totals, in bits
    pub h_y: f64,
    /// H(Y|A) = Σₐ p(a)·H(Y | A = a), in bits
    pub h_y_given_a: f64,
    /// I(Y; A) = H(Y) − H(Y|A), in bits
    pub mutual_information: f64,
}

/// The three numbers of `counts` (classes 1…C only). With one area, H(Y|A) is H(Y) exactly: the
/// area's column is the totals and its weight is N/N = 1.
pub fn entropies(counts: &Counts) -> Entropies {
    let classes = 1..counts.classes;
    let totals: Vec<u64> = classes.clone().map(|c| counts.class_total(c)).collect();
    let h_y = entropy(totals.iter().copied());
    let n: u64 = totals.iter().sum();
    let mut h_y_given_a = 0.0;
    if n > 0 {
        for a in 0..counts.areas {
            let column = classes.clone().map(|c| counts.get(c, a));
            let n_a: u64 = column.clone().sum();
            if n_a > 0 {
                h_y_given_a += (n_a as f64 / n as f64) * entropy(column);
            }
        }
    }
    Entropies {
        h_y,
        h_y_given_a,
        mutual_information: h_y - h_y_given_a,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    #[test]
    fn known_values() {
        assert_eq!(entropy([1u64, 1].into_iter()), 1.0);
        assert_eq!(entropy([5u64, 0, 5, 5, 5].into_iter()), 2.0);
        assert_eq!(entropy([7u64].into_iter()), 0.0);
        assert_eq!(entropy([0u64, 0].into_iter()), 0.0);
    }
    #[test]
    fn a_partition_that_separates_the_classes_leaves_no_entropy() {
        // classes 0 (ignore), 1, 2; two areas: class 1 all in area 0, class 2 all in area 1
        let mut c = Counts::new(3, 2);
        c.add(1, 0, 10);
        c.add(2, 1, 10);
        c.add(0, 0, 99);
        let e = entropies(&c);
        assert_eq!(e.h_y, 1.0);
        assert_eq!(e.h_y_given_a, 0.0);
        assert_eq!(e.mutual_information, 1.0);
        // mixed evenly: nothing learnt from the area
        let mut c = Counts::new(3, 2);
        for a in 0..2 {
            c.add(1, a, 4);
            c.add(2, a, 4);
        }
        let e = entropies(&c);
        assert_eq!(
            (e.h_y, e.h_y_given_a, e.mutual_information),
            (1.0, 1.0, 0.0)
        );
    }
}
