//! Geometric nested dissection of the contacts, a fill-reducing order for the factorisations of
//! [`crate::normal`].
//!
//! Two force columns are coupled in `[K_s; K_m]ᵀ[K_s; K_m]` exactly when their contacts share a
//! particle (both appear in that particle's stress and momentum rows). Split the particles of a
//! set of contacts in two halves by the median centre coordinate along the longest side of their
//! bounding box: contacts with both particles in one half couple only to contacts touching that
//! half, so the contacts joining the two halves form a vertex separator of the contact graph.
//! Ordering each half recursively and the separator last keeps the fill inside the halves and
//! confines the dense fronts to the separators (George's nested dissection, with the particle
//! positions standing in for a graph partitioner). A wall contact belongs to its particle's half.
//! The recursion stops at `leaf` contacts; the caller orders within each block (minimum degree).

/// Blocks of contacts in nested-dissection elimination order (leaves and separators; a block's
/// contacts in input order). `ends[c]`: particle indices of contact `c` (`None` for a wall);
/// `centre[p]`: particle centres; sets of at most `leaf` contacts are not split.
pub(crate) fn nested_dissection(
    ends: &[(Option<usize>, Option<usize>)],
    centre: &[[f64; 3]],
    leaf: usize,
) -> Vec<Vec<usize>> {
    let mut order = Vec::new();
    let mut side = vec![0u8; centre.len()];
    let all: Vec<usize> = (0..ends.len()).collect();
    split(&all, ends, centre, leaf.max(1), &mut side, &mut order);
    order
}

fn particles_of(c: usize, ends: &[(Option<usize>, Option<usize>)]) -> impl Iterator<Item = usize> {
    let (a, b) = ends[c];
    a.into_iter().chain(b)
}

fn split(
    set: &[usize],
    ends: &[(Option<usize>, Option<usize>)],
    centre: &[[f64; 3]],
    leaf: usize,
    side: &mut [u8],
    order: &mut Vec<Vec<usize>>,
) {
    if set.len() <= leaf {
        order.push(set.to_vec());
        return;
    }
    let mut parts: Vec<usize> = set.iter().flat_map(|&c| particles_of(c, ends)).collect();
    parts.sort_unstable();
    parts.dedup();
    let mut lo = [f64::INFINITY; 3];
    let mut hi = [f64::NEG_INFINITY; 3];
    for &p in &parts {
        for k in 0..3 {
            lo[k] = lo[k].min(centre[p][k]);
            hi[k] = hi[k].max(centre[p][k]);
        }
    }
    let axis = (0..3)
        .max_by(|&a, &b| (hi[a] - lo[a]).total_cmp(&(hi[b] - lo[b])))
        .unwrap_or(0);
    let half = parts.len() / 2;
    parts.select_nth_unstable_by(half, |&a, &b| {
        centre[a][axis].total_cmp(&centre[b][axis]).then(a.cmp(&b))
    });
    for (i, &p) in parts.iter().enumerate() {
        side[p] = u8::from(i >= half);
    }
    let (mut a, mut b, mut s) = (Vec::new(), Vec::new(), Vec::new());
    for &c in set {
        let mut sides = particles_of(c, ends).map(|p| side[p]);
        let first = sides.next().unwrap_or(0);
        if sides.all(|x| x == first) {
            if first == 0 {
                a.push(c)
            } else {
                b.push(c)
            }
        } else {
            s.push(c);
        }
    }
    if a.is_empty() || b.is_empty() {
        order.push(set.to_vec());
        return;
    }
    split(&a, ends, centre, leaf, side, order);
    split(&b, ends, centre, leaf, side, order);
    if !s.is_empty() {
        order.push(s);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A chain of 100 particles with contacts between neighbours: every contact appears once,
    /// and the last contact placed is a separator (it joins the two halves of the first split).
    #[test]
    fn chain_order_is_a_permutation_with_the_middle_contact_last() {
        let n = 100;
        let centre: Vec<[f64; 3]> = (0..n).map(|i| [i as f64, 0.0, 0.0]).collect();
        let ends: Vec<(Option<usize>, Option<usize>)> =
            (0..n - 1).map(|i| (Some(i), Some(i + 1))).collect();
        let blocks = nested_dissection(&ends, &centre, 4);
        let order: Vec<usize> = blocks.concat();
        let mut sorted = order.clone();
        sorted.sort_unstable();
        assert_eq!(sorted, (0..n - 1).collect::<Vec<_>>());
        // Median split of 100 particles: 0..50 | 50..100, the separator is contact 49 (49–50).
        assert_eq!(blocks.last().unwrap(), &vec![49]);
    }
}
