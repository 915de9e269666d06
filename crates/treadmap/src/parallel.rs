//! Parallel reductions whose floating-point results do not depend on scheduling.
//!
//! rayon's `fold`, `reduce` and `sum` split the work where idle threads steal it, so the order
//! in which a floating-point sum is taken, and with it the sum's last digits, changes from run
//! to run and with the number of threads: two `contact` or `compare` runs on the same files
//! wrote reports that differed in the 16th digit. These reduce fixed-size chunks in parallel
//! and then combine the chunks' results in chunk order, so a report is the same to the bit
//! whichever thread took which chunk and however many threads there are.

use rayon::prelude::*;

/// Items one chunk folds on one thread: large enough that the chunks' partial results are few
/// next to the items (a frame's 100 000 nodes make 25), small enough to share a few thousand
/// items among two to a few dozen threads.
pub const CHUNK: usize = 4096;

/// The chunks' partial results, combined in chunk order.
pub fn reduce_in_order<A: Send>(
    partials: impl IndexedParallelIterator<Item = A>,
    identity: impl Fn() -> A,
    merge: impl Fn(A, A) -> A,
) -> A {
    let partials: Vec<A> = partials.collect();
    partials.into_iter().fold(identity(), merge)
}

/// `items` folded chunk by chunk in parallel (each chunk from `identity()`, in item order),
/// the chunks' results then merged in chunk order.
pub fn fold_in_order<T: Sync, A: Send>(
    items: &[T],
    identity: impl Fn() -> A + Sync + Send,
    fold: impl Fn(A, &T) -> A + Sync + Send,
    merge: impl Fn(A, A) -> A,
) -> A {
    reduce_in_order(
        items
            .par_chunks(CHUNK)
            .map(|chunk| chunk.iter().fold(identity(), &fold)),
        &identity,
        merge,
    )
}

/// Σ `term(item)`, in the order of [`fold_in_order`].
pub fn sum_in_order<T: Sync>(items: &[T], term: impl Fn(&T) -> f64 + Sync + Send) -> f64 {
    fold_in_order(items, || 0.0, |sum, item| sum + term(item), |a, b| a + b)
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};

    fn in_pool<R: Send>(threads: usize, work: impl FnOnce() -> R + Send) -> R {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap()
            .install(work)
    }

    /// Terms of very different sizes, so that a sum taken in another order differs in its
    /// last digits.
    fn terms(n: usize) -> Vec<f64> {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
        (0..n)
            .map(|_| rng.random_range(-1.0..1.0) * 10f64.powi(rng.random_range(-6..6)))
            .collect()
    }

    #[test]
    fn a_sum_is_the_same_to_the_bit_on_any_number_of_threads() {
        let values = terms(100_003);
        let one = in_pool(1, || sum_in_order(&values, |v| *v));
        for threads in [2, 3, 5, 8] {
            for _ in 0..4 {
                let many = in_pool(threads, || sum_in_order(&values, |v| *v));
                assert_eq!(many.to_bits(), one.to_bits(), "{threads} threads");
            }
        }
        // The same chunks summed one after the other.
        let serial = values
            .chunks(CHUNK)
            .map(|c| c.iter().fold(0.0, |s, v| s + v))
            .fold(0.0, |s, c| s + c);
        assert_eq!(one.to_bits(), serial.to_bits());
        // The terms are such that another order gives other bits (or the test could not fail).
        let reversed: f64 = values.iter().rev().sum();
        assert_ne!(reversed.to_bits(), one.to_bits());
    }

    #[test]
    fn a_fold_keeps_the_items_in_order() {
        // A fold that is not commutative: the items' indices in order, chunk after chunk.
        let items: Vec<usize> = (0..3 * CHUNK + 17).collect();
        let seen = in_pool(3, || {
            fold_in_order(
                &items,
                Vec::new,
                |mut seen, &i| {
                    seen.push(i);
                    seen
                },
                |mut a, b| {
                    a.extend(b);
                    a
                },
            )
        });
        assert_eq!(seen, items);
        assert_eq!(
            fold_in_order(&[] as &[f64], || 1.5, |a, b| a + b, |a, b| a + b),
            1.5
        );
    }
}
