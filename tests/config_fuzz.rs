//! Mutation fuzzing of the shipped scenes and trajectories: thousands of damaged variants
//! (bytes deleted, tokens inserted, numbers replaced by extremes, lines
//! duplicated, characters swapped). Not one may panic: each is an error
//! or a valid scene, and a valid scene builds a layout with every
//! invariant.

use std::panic::{AssertUnwindSafe, catch_unwind};
use std::path::Path;

use grm::config;
use grm::layout;

mod common;
use common::Rng;

const TOKENS: &[&str] = &[
    "(", ")", "[", "]", ",", ":", "-", "0", "1e999", "NaN", "\"", "Some(", "None", "Add(", "x: 1,",
    "//", "/*", "Box(", "'", "r#\"", "\u{2028}", "\\",
];
const NUMBERS: &[&str] = &[
    "0",
    "-1",
    "0.0",
    "-0.5",
    "1e308",
    "-1e308",
    "inf",
    "NaN",
    "4294967296",
    "99999999999999999999",
    "1025",
    "0.5",
    "1e-320",
    "18446744073709551616",
    "-0",
];

fn mutate(src: &str, rng: &mut Rng) -> String {
    let mut c: Vec<char> = src.chars().collect();
    let at = rng.below(c.len());
    match rng.below(5) {
        0 => {
            let n = 1 + rng.below(8);
            c.drain(at..(at + n).min(c.len()));
        }
        1 => {
            let t = TOKENS[rng.below(TOKENS.len())];
            c.splice(at..at, t.chars());
        }
        2 => {
            // Replace the number starting at or after `at`.
            if let Some(s) = (at..c.len()).find(|&i| c[i].is_ascii_digit()) {
                let e = (s..c.len())
                    .find(|&i| !(c[i].is_ascii_digit() || c[i] == '.'))
                    .unwrap_or(c.len());
                let n = NUMBERS[rng.below(NUMBERS.len())];
                c.splice(s..e, n.chars());
            }
        }
        3 => {
            let text: String = c.iter().collect();
            let lines: Vec<&str> = text.lines().collect();
            let l = rng.below(lines.len());
            let mut out: Vec<&str> = lines.clone();
            out.insert(l, lines[l]);
            return out.join("\n");
        }
        _ => {
            let b = rng.below(c.len());
            c.swap(at, b);
        }
    }
    c.into_iter().collect()
}

#[test]
fn damaged_configs_never_panic() {
    let mut rng = Rng(0x5EED_2026);
    let mut panics = Vec::new();
    let (mut parsed, mut built) = (0, 0);
    let mut files: Vec<_> = std::fs::read_dir("configs/scenes")
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "ron"))
        .collect();
    files.sort();
    for path in &files {
        let src = std::fs::read_to_string(path).unwrap();
        for n in 0..400 {
            let text = mutate(&src, &mut rng);
            let result = catch_unwind(AssertUnwindSafe(|| {
                let Ok(scene) = config::parse(
                    &text,
                    Path::new("mutant.ron"),
                    Some(Path::new("configs/scenes")),
                ) else {
                    return (false, false);
                };
                // Building every valid mutant of the larger scenes would take
                // minutes in a debug build: every one of the small scene, a
                // sample of the rest.
                let small = scene.grid.len() <= 40_000;
                if !(small || n % 25 == 0) || scene.grid.len() > 400_000 {
                    return (true, false);
                }
                let opts = scene.build_options();
                let l = layout::build(&scene.grid, &opts);
                let inv = layout::validate(&l, &scene.grid, &opts.densities);
                assert!(inv.all(), "invariants {inv:?}");
                (true, true)
            }));
            match result {
                Ok((p, b)) => {
                    parsed += p as usize;
                    built += b as usize;
                }
                Err(_) => panics.push(format!("{}: mutant {n}:\n{text}", path.display())),
            }
        }
    }
    // Trajectories: parse and sample every valid mutant.
    let mut trajectories: Vec<_> = std::fs::read_dir("configs/trajectories")
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "ron"))
        .collect();
    trajectories.sort();
    assert!(!trajectories.is_empty());
    let mut sampled = 0;
    for path in &trajectories {
        let src = std::fs::read_to_string(path).unwrap();
        for n in 0..400 {
            let text = mutate(&src, &mut rng);
            let result = catch_unwind(AssertUnwindSafe(|| {
                let Ok(t) = config::trajectory::parse(&text, Path::new("mutant.ron"), 1e-3) else {
                    return false;
                };
                for k in 0..20 {
                    let (p, q) = grm::model::pose_parts(&t.pose_at(k as f64 * 0.2 - 0.5));
                    assert!(p.iter().chain(&q).all(|x| x.is_finite()), "{p:?} {q:?}");
                }
                true
            }));
            match result {
                Ok(s) => sampled += s as usize,
                Err(_) => panics.push(format!("{}: mutant {n}:\n{text}", path.display())),
            }
        }
    }
    assert!(
        panics.is_empty(),
        "{} mutants panicked; first:\n{}",
        panics.len(),
        panics[0]
    );
    // The mutations must exercise both paths.
    assert!(sampled > 50, "only {sampled} trajectory mutants parsed");
    assert!(parsed > 100 && built > 50, "parsed {parsed}, built {built}");
}
