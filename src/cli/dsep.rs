//! `adacred dsep`: d-separation queries on the DBN unrolled from a masks file (thin wrapper
//! over `adacred_causal::Unrolled::d_separated`).

use std::io::{BufRead, BufReader, BufWriter, Write};
use std::path::{Path, PathBuf};

use adacred_causal::{Masks, Unrolled, Var, parse_var_list};
use anyhow::{Context, Result, bail};
use clap::Args;
use serde::{Deserialize, Serialize};

/// Arguments of `adacred dsep`.
#[derive(Args, Debug)]
#[command(
    after_help = "Notation: NAME@T is a variable of the DBN unrolled over slices 0..=H, T an absolute time
in 0..=H: g3@4 is latent g3 in slice 4, a0@3 action a0 in slice 3, r@6 the reward of slice 6.
(`ci-test` differs: its g0@-1 / g0@0 are relative times in the lagged view, -1 = the lagged
slice t-1, 0 = the current slice t.)

Output: one line per query, ending in `separated` or in `connected via PATH` (an active path,
arrows as in the graph); `--queries` prints one JSON answer per line instead.

Examples (g2 is a distractor of this dataset: connected to r@6 through g1, separated given
g^min at slice 4, which `truth` lists):
  adacred generate --seed 1 --out data/ex1
  adacred truth --masks data/ex1/masks.json
  adacred dsep --masks data/ex1/masks.json --horizon 8 --x g2@4 --y r@6
  adacred dsep --masks data/ex1/masks.json --horizon 8 --x g2@4 --y r@6 --given g0@4,g1@4,g3@4,g4@4,g7@4,g8@4,g9@4
  echo '{\"x\":[\"g3@4\"],\"y\":[\"r@6\"],\"given\":[\"g0@4\"]}' > queries.jsonl
  adacred dsep --masks data/ex1/masks.json --horizon 8 --queries queries.jsonl"
)]
pub struct DsepArgs {
    /// Masks file (masks.json schema).
    #[arg(long)]
    pub masks: PathBuf,
    /// Horizon H: the graph has slices 0..=H; variables carry absolute times 0..=H (g3@4,
    /// a0@3, r@6), not the relative -1 / 0 of `ci-test`.
    #[arg(long)]
    pub horizon: usize,
    /// X: comma-separated variables, e.g. `g1@4`.
    #[arg(long, default_value = "", required_unless_present = "queries")]
    pub x: String,
    /// Y: comma-separated variables, e.g. `r@6`.
    #[arg(long, default_value = "", required_unless_present = "queries")]
    pub y: String,
    /// Z: comma-separated conditioning variables (may be empty).
    #[arg(long, default_value = "")]
    pub given: String,
    /// Batch mode: a JSONL file with one {"x":[..],"y":[..],"given":[..]} per line; prints one
    /// {"separated":bool,"path":[..]|null} per line, in order.
    #[arg(long, conflicts_with_all = ["x", "y", "given"])]
    pub queries: Option<PathBuf>,
    /// Query the mutilated graph do(a) (policy edges removed).
    #[arg(long = "do-actions")]
    pub do_actions: bool,
}

/// One batch answer, fields in the documented order.
#[derive(Serialize)]
struct Answer {
    separated: bool,
    path: Option<Vec<String>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct QueryLine {
    x: Vec<String>,
    y: Vec<String>,
    #[serde(default)]
    given: Vec<String>,
}

/// Reads and validates a masks file.
pub fn load_masks(path: &Path) -> Result<Masks> {
    let text = std::fs::read_to_string(path)
        .with_context(|| format!("reading masks file {}", path.display()))?;
    Masks::from_json(adacred_synthetic::io::strip_bom(&text))
        .with_context(|| format!("masks file {}", path.display()))
}

fn parse_vars(items: &[String]) -> Result<Vec<Var>> {
    items
        .iter()
        .map(|s| s.parse::<Var>().map_err(anyhow::Error::from))
        .collect()
}

/// Runs `adacred dsep`.
pub fn run(args: &DsepArgs) -> Result<()> {
    let masks = load_masks(&args.masks)?;
    let g = if args.do_actions {
        Unrolled::intervened(&masks, args.horizon)?
    } else {
        Unrolled::new(&masks, args.horizon)?
    };
    match &args.queries {
        Some(file) => batch(&g, file),
        None => {
            let x = parse_var_list(&args.x).context("--x")?;
            let y = parse_var_list(&args.y).context("--y")?;
            let z = parse_var_list(&args.given).context("--given")?;
            let r = g.d_separated(&x, &y, &z)?;
            println!("{}", answer_line(&g, &x, &y, &z, r.witness.as_deref()));
            Ok(())
        }
    }
}

/// The single-query answer: `{X} vs {Y} given {Z}: separated` or `…: connected via PATH`
/// (never the ⟂ sign next to "connected").
fn answer_line(g: &Unrolled, x: &[Var], y: &[Var], z: &[Var], witness: Option<&[Var]>) -> String {
    let set = |v: &[Var]| v.iter().map(Var::to_string).collect::<Vec<_>>().join(", ");
    let head = format!("{{{}}} vs {{{}}} given {{{}}}", set(x), set(y), set(z));
    match witness {
        None => format!("{head}: separated"),
        Some(w) => format!("{head}: connected via {}", g.format_path(w)),
    }
}

fn batch(g: &Unrolled, file: &Path) -> Result<()> {
    let f = std::fs::File::open(file)
        .with_context(|| format!("opening queries file {}", file.display()))?;
    let out = std::io::stdout();
    let mut out = BufWriter::new(out.lock());
    answer_lines(g, BufReader::new(f), &mut out)
        .with_context(|| format!("queries file {}", file.display()))?;
    out.flush()?;
    Ok(())
}

/// Answers one JSON query per input line, one JSON answer per output line.
fn answer_lines(g: &Unrolled, input: impl BufRead, out: &mut impl Write) -> Result<()> {
    for (n, line) in input.lines().enumerate() {
        let lineno = n + 1;
        let res = (|| -> Result<String> {
            let line = line?;
            // a byte-order mark may open the file
            let line = if n == 0 {
                adacred_synthetic::io::strip_bom(&line)
            } else {
                &line
            };
            if line.trim().is_empty() {
                bail!("empty line (expected one JSON query per line)");
            }
            let q: QueryLine = serde_json::from_str(line)?;
            let r = g.d_separated(
                &parse_vars(&q.x)?,
                &parse_vars(&q.y)?,
                &parse_vars(&q.given)?,
            )?;
            let path = r
                .witness
                .map(|w| w.iter().map(Var::to_string).collect::<Vec<_>>());
            Ok(serde_json::to_string(&Answer {
                separated: r.separated,
                path,
            })?)
        })()
        .with_context(|| format!("line {lineno}"))?;
        writeln!(out, "{res}")?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn e1() -> Unrolled {
        let m = Masks::from_json(
            r#"{"g_to_g":[[0,0],[1,0]],"a_to_g":[[],[]],"r_to_g":[1,0],"g_to_r":[1,0],"a_to_r":[],"g_to_o":[1,1]}"#,
        )
        .unwrap();
        Unrolled::new(&m, 8).unwrap()
    }

    #[test]
    fn a_single_answer_says_separated_or_connected_via_the_path() {
        let g = e1();
        let v = |s: &str| parse_var_list(s).unwrap();
        let (x, y) = (v("g1@4"), v("r@6"));
        let open = g.d_separated(&x, &y, &v("g0@4")).unwrap();
        let line = answer_line(&g, &x, &y, &v("g0@4"), open.witness.as_deref());
        assert_eq!(
            line,
            "{g1@4} vs {r@6} given {g0@4}: connected via g1@4 ← g0@3 → r@4 → g0@5 → r@6"
        );
        let closed = g.d_separated(&x, &y, &v("g0@4,r@4")).unwrap();
        let line = answer_line(&g, &x, &y, &v("g0@4,r@4"), closed.witness.as_deref());
        assert_eq!(line, "{g1@4} vs {r@6} given {g0@4, r@4}: separated");
        assert!(!line.contains('⟂'));
    }

    #[test]
    fn batch_answers_in_order_with_paths() {
        let input = concat!(
            r#"{"x":["g1@4"],"y":["r@6"],"given":["g0@4"]}"#,
            "\n",
            r#"{"x":["g1@4"],"y":["r@6"],"given":["g0@4","r@4"]}"#,
            "\n"
        );
        let mut out = Vec::new();
        answer_lines(&e1(), input.as_bytes(), &mut out).unwrap();
        let text = String::from_utf8(out).unwrap();
        let lines: Vec<&str> = text.lines().collect();
        assert_eq!(
            lines,
            vec![
                r#"{"separated":false,"path":["g1@4","g0@3","r@4","g0@5","r@6"]}"#,
                r#"{"separated":true,"path":null}"#,
            ]
        );
    }

    #[test]
    fn batch_errors_name_the_line() {
        for (input, needle) in [
            (
                "{\"x\":[\"g1@4\"],\"y\":[\"r@6\"]}\n{\"x\":[\"g9@4\"],\"y\":[\"r@6\"]}\n",
                "g9@4",
            ),
            ("{\"x\":[\"g1@4\"],\"y\":[\"r@6\"]}\n\n", "empty line"),
            (
                "{\"x\":[\"g1@4\"],\"y\":[\"r@6\"]}\n{\"x\":[\"g1@4\"],\"y\":[\"g1@4\"]}",
                "g1@4",
            ),
        ] {
            let mut out = Vec::new();
            let e = answer_lines(&e1(), input.as_bytes(), &mut out).unwrap_err();
            let msg = format!("{e:#}");
            assert!(msg.contains("line 2") && msg.contains(needle), "{msg}");
            assert_eq!(String::from_utf8(out).unwrap().lines().count(), 1);
        }
    }

    #[test]
    fn a_byte_order_mark_opens_queries_and_masks_files() {
        let input = "\u{feff}{\"x\":[\"g1@4\"],\"y\":[\"r@6\"],\"given\":[\"g0@4\",\"r@4\"]}\n";
        let mut out = Vec::new();
        answer_lines(&e1(), input.as_bytes(), &mut out).unwrap();
        assert_eq!(
            String::from_utf8(out).unwrap(),
            "{\"separated\":true,\"path\":null}\n"
        );
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("masks.json");
        std::fs::write(
            &p,
            "\u{feff}{\"g_to_g\":[[0,0],[1,0]],\"a_to_g\":[[],[]],\"r_to_g\":[1,0],\"g_to_r\":[1,0],\"a_to_r\":[],\"g_to_o\":[1,1]}",
        )
        .unwrap();
        assert_eq!(load_masks(&p).unwrap().d(), 2);
    }

    /// Bounded fuzzing of the query JSONL parser (fixed seed): arbitrary lines and mutated
    /// valid ones never panic; a rejected file reports the 1-based line of the bad query, and
    /// the answers before it were written.
    #[test]
    fn fuzzed_query_lines_never_panic_and_errors_name_the_line() {
        use proptest::prelude::*;
        use proptest::test_runner::{Config, RngSeed, TestRunner};
        let g = e1();
        let valid = r#"{"x":["g1@4"],"y":["r@6"],"given":["g0@4"]}"#;
        let line = prop_oneof![
            prop::collection::vec(any::<u8>(), 0..64)
                .prop_map(|b| String::from_utf8_lossy(&b).replace('\n', " ")),
            (0..valid.len(), "[a-z0-9@\"\\[\\],:{} -]{0,6}", 0usize..4).prop_map(
                move |(at, ins, del)| {
                    let mut s = valid.to_string();
                    let at = (0..=at).rev().find(|&k| s.is_char_boundary(k)).unwrap_or(0);
                    let end = (at + del).min(s.len());
                    let end = (end..=s.len()).find(|&k| s.is_char_boundary(k)).unwrap();
                    s.replace_range(at..end, &ins);
                    s
                }
            ),
        ];
        let mut runner = TestRunner::new(Config {
            cases: 3000,
            rng_seed: RngSeed::Fixed(7),
            failure_persistence: None,
            ..Config::default()
        });
        runner
            .run(&line, |bad| {
                let input = format!("{valid}\n{bad}\n");
                let mut out = Vec::new();
                if let Err(e) = answer_lines(&g, input.as_bytes(), &mut out) {
                    let msg = format!("{e:#}");
                    prop_assert!(msg.contains("line 2"), "{msg}");
                    prop_assert_eq!(String::from_utf8(out).unwrap().lines().count(), 1);
                }
                Ok(())
            })
            .unwrap();
    }
}
