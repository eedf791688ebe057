//! Property tests on everything that reads user input — the RON pipeline loader, the `--set`
//! parser and the CSV packing reader: whatever the bytes, an error or a value, never a panic.

use proptest::prelude::*;
use sinterdem::config::parse_pipeline;
use sinterdem::powder::parse_packing_csv;
use sinterdem::ron_edit::apply_override;
use std::path::Path;

const BASE: &str = include_str!("pipelines/small_die.ron");

proptest! {
    #![proptest_config(ProptestConfig { cases: 300, ..ProptestConfig::default() })]

    #[test]
    fn mutated_pipelines_never_panic(pos in 0usize..2000, len in 0usize..12, junk in "[ -~]{0,12}") {
        let mut s = BASE.to_string();
        let start = s.char_indices().map(|c| c.0).nth(pos % s.chars().count()).unwrap_or(0);
        let end = s.char_indices().map(|c| c.0).find(|&i| i >= start + len).unwrap_or(s.len());
        s.replace_range(start..end, &junk);
        let _ = parse_pipeline(&s, Path::new("fuzz.ron"), &[]);
    }

    #[test]
    fn arbitrary_text_never_panics_the_loader(text in "\\PC{0,300}") {
        let _ = parse_pipeline(&text, Path::new("fuzz.ron"), &[]);
    }

    #[test]
    fn set_overrides_never_panic(path in "[a-z_.0-9]{0,30}", value in "[ -~]{0,20}") {
        let assignment = format!("{path}={value}");
        if let Ok(edited) = apply_override(BASE, &assignment) {
            let _ = parse_pipeline(&edited, Path::new("fuzz.ron"), &[]);
        }
        let _ = parse_pipeline(BASE, Path::new("fuzz.ron"), &[assignment]);
    }

    #[test]
    fn packing_csv_never_panics(text in "[-0-9a-z.,#e\\n ]{0,300}") {
        let _ = parse_packing_csv(&text, Path::new("fuzz.csv"));
    }
}
