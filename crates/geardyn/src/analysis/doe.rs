//! Designs of experiments: factorial case lists, parallel execution with
//! results independent of the thread count, and main effects and interactions.

use rayon::prelude::*;

/// One factor and its levels.
#[derive(Debug, Clone, PartialEq)]
pub struct Factor {
    /// Name (for a config-driven design, the config key it sets).
    pub name: String,
    /// Levels, in order (the first is "low" in a two-level design).
    pub levels: Vec<f64>,
}

/// One case: the level index of every factor.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Case {
    /// Case number, 0-based, in standard order (the first factor changes fastest).
    pub index: usize,
    /// Level index per factor.
    pub levels: Vec<usize>,
}

/// The full factorial design in standard (Yates) order: the first factor
/// changes fastest, as in the paper's Table 2.
pub fn full_factorial(factors: &[Factor]) -> Vec<Case> {
    let n: usize = factors.iter().map(|f| f.levels.len()).product();
    (0..n)
        .map(|index| {
            let mut rest = index;
            let levels = factors
                .iter()
                .map(|f| {
                    let l = rest % f.levels.len();
                    rest /= f.levels.len();
                    l
                })
                .collect();
            Case { index, levels }
        })
        .collect()
}

/// Runs `job` on every case on `threads` threads (0: all cores). Results come
/// back in case order, whatever the thread count or the order of completion;
/// `on_done` is called as each case finishes (from worker threads).
pub fn run_parallel<T: Send, E: Send>(
    cases: &[Case],
    threads: usize,
    job: impl Fn(&Case) -> Result<T, E> + Sync,
    on_done: impl Fn(&Case, &Result<T, E>) + Sync,
) -> Vec<Result<T, E>> {
    let work = || {
        cases
            .par_iter()
            .map(|c| {
                let r = job(c);
                on_done(c, &r);
                r
            })
            .collect()
    };
    match rayon::ThreadPoolBuilder::new().num_threads(threads).build() {
        Ok(pool) => pool.install(work),
        Err(_) => work(),
    }
}

/// `n` cases numbered 0 to n - 1 without levels: the jobs of [`run_parallel`]
/// when it runs groups of cases (batches) rather than single cases.
pub fn numbered(n: usize) -> Vec<Case> {
    (0..n)
        .map(|index| Case {
            index,
            levels: Vec::new(),
        })
        .collect()
}

/// How many of `cases` simulations to step together per batch on `threads`
/// threads (0: all cores): up to four, but few enough that every thread gets a
/// batch (a batch's results equal single runs, so this only sets the speed).
pub fn cases_per_batch(cases: usize, threads: usize) -> usize {
    let workers = if threads == 0 {
        std::thread::available_parallelism().map_or(1, |n| n.get())
    } else {
        threads
    };
    cases.div_ceil(workers.max(1)).clamp(1, 4)
}

/// Main effect of a two-level factor and two-factor interactions, by contrasts
/// (Montgomery, Design and Analysis of Experiments, ch. 6): effect = mean of the
/// response at the high level minus the mean at the low level; the AB
/// interaction is half the difference between the effect of A at high B and at low B.
#[derive(Debug, Clone, PartialEq)]
pub struct Effects {
    /// Main effect per factor.
    pub main: Vec<f64>,
    /// (i, j, interaction) for every pair i < j.
    pub interactions: Vec<(usize, usize, f64)>,
}

/// Effects of a full two-level factorial; `None` unless every factor has two levels.
pub fn two_level_effects(factors: &[Factor], cases: &[Case], response: &[f64]) -> Option<Effects> {
    if factors.iter().any(|f| f.levels.len() != 2)
        || cases.len() != response.len()
        || cases.is_empty()
    {
        return None;
    }
    let sign = |c: &Case, i: usize| if c.levels[i] == 1 { 1.0 } else { -1.0 };
    let half = cases.len() as f64 / 2.0;
    let contrast = |f: &dyn Fn(&Case) -> f64| {
        cases
            .iter()
            .zip(response)
            .map(|(c, y)| f(c) * y)
            .sum::<f64>()
            / half
    };
    let main = (0..factors.len())
        .map(|i| contrast(&|c| sign(c, i)))
        .collect();
    let mut interactions = Vec::new();
    for i in 0..factors.len() {
        for j in i + 1..factors.len() {
            interactions.push((i, j, contrast(&|c| sign(c, i) * sign(c, j))));
        }
    }
    Some(Effects { main, interactions })
}

/// Mean response at each level of each factor (for designs with any number of levels).
pub fn level_means(factors: &[Factor], cases: &[Case], response: &[f64]) -> Vec<Vec<f64>> {
    factors
        .iter()
        .enumerate()
        .map(|(i, f)| {
            (0..f.levels.len())
                .map(|l| {
                    let ys: Vec<f64> = cases
                        .iter()
                        .zip(response)
                        .filter(|(c, _)| c.levels[i] == l)
                        .map(|(_, y)| *y)
                        .collect();
                    ys.iter().sum::<f64>() / ys.len().max(1) as f64
                })
                .collect()
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn f(name: &str, n: usize) -> Factor {
        Factor {
            name: name.into(),
            levels: (0..n).map(|i| i as f64).collect(),
        }
    }

    #[test]
    fn factorial_order_and_effects() {
        let fs = [f("a", 2), f("b", 2), f("c", 2)];
        let cases = full_factorial(&fs);
        assert_eq!(cases.len(), 8);
        assert_eq!(cases[1].levels, vec![1, 0, 0]);
        assert_eq!(cases[6].levels, vec![0, 1, 1]);
        // y = 10 + 3 a + 1 b + 2 a b (coded -1/+1): effects are twice the coefficients.
        let y: Vec<f64> = cases
            .iter()
            .map(|c| {
                let s = |i: usize| if c.levels[i] == 1 { 1.0 } else { -1.0 };
                10.0 + 3.0 * s(0) + 1.0 * s(1) + 2.0 * s(0) * s(1)
            })
            .collect();
        let e = two_level_effects(&fs, &cases, &y).unwrap();
        assert!(
            (e.main[0] - 6.0).abs() < 1e-12
                && (e.main[1] - 2.0).abs() < 1e-12
                && e.main[2].abs() < 1e-12
        );
        assert!((e.interactions[0].2 - 4.0).abs() < 1e-12);
        assert!(e.interactions[1].2.abs() < 1e-12 && e.interactions[2].2.abs() < 1e-12);
        let general = [f("a", 3), f("b", 2)];
        let cs = full_factorial(&general);
        assert_eq!(cs.len(), 6);
        let yy: Vec<f64> = cs.iter().map(|c| c.levels[0] as f64 * 2.0).collect();
        let m = level_means(&general, &cs, &yy);
        assert_eq!(m[0], vec![0.0, 2.0, 4.0]);
    }

    #[test]
    fn results_do_not_depend_on_the_thread_count() {
        let cases = full_factorial(&[f("a", 5), f("b", 4)]);
        let job =
            |c: &Case| -> Result<f64, ()> { Ok((c.index as f64).sin() * 1e3 + c.levels[1] as f64) };
        let one = run_parallel(&cases, 1, job, |_, _| {});
        let two = run_parallel(&cases, 2, job, |_, _| {});
        let many = run_parallel(&cases, 7, job, |_, _| {});
        assert_eq!(one, two);
        assert_eq!(one, many);
    }
}
