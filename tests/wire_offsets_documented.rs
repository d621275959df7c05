//! The offset tables of `docs/ipc.md` are the records' layouts: each
//! `### \`grm_Name\` (N bytes, align A)` section's table is parsed and
//! compared, row by row, with `offset_of!`, the field's type and size,
//! and the record's size and alignment; the rows must cover the record
//! from 0 to its size, so a field added to `grm::ipc::msg` and not to the
//! page (or one moved) fails here. Before, `grm_TickRecord` had no table
//! and the others were checked at a few offsets only.

use std::mem::{align_of, offset_of, size_of};

use grm::ipc::msg::{Control, Feedback, Pose, SnapshotHeader, TickRecord, TopologyHeader};

/// A record's field as the page gives it: offset, name (`padding` for
/// `_pad`) and type.
type Row = (usize, String, String);

/// The type name of a value, as the page writes it (`u64`, `[f32; 3]`).
fn type_of<F>(_: &F) -> String {
    std::any::type_name::<F>().to_string()
}

/// The rows of record `$t`, from the code: every field listed, in order.
macro_rules! rows {
    ($t:ty; $($f:ident),* $(,)?) => {{
        let v = <$t>::default();
        let name = |n: &str| if n == "_pad" { "padding".to_string() } else { n.to_string() };
        let rows: Vec<(Row, usize)> = vec![$(
            ((offset_of!($t, $f), name(stringify!($f)), type_of(&v.$f)), size_of_val(&v.$f)),
        )*];
        (rows, size_of::<$t>(), align_of::<$t>())
    }};
}

/// The page's sections: record name → (size, align, rows).
fn documented() -> Vec<(String, usize, usize, Vec<Row>)> {
    let page = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/docs/ipc.md"))
        .expect("docs/ipc.md");
    let mut out = Vec::new();
    let mut lines = page.lines().peekable();
    while let Some(line) = lines.next() {
        let Some(rest) = line.strip_prefix("### `grm_") else {
            continue;
        };
        let (name, rest) = rest.split_once('`').unwrap();
        // ` (160 bytes, align 8)…`
        let nums: Vec<usize> = rest
            .split(|c: char| !c.is_ascii_digit())
            .filter(|s| !s.is_empty())
            .take(2)
            .map(|s| s.parse().unwrap())
            .collect();
        let mut rows = Vec::new();
        // The section's first table whose header starts `| offset |`.
        for l in lines.by_ref() {
            if l.starts_with("| offset |") {
                break;
            }
            assert!(!l.starts_with("## "), "grm_{name} has no offset table");
        }
        lines.next(); // |---|
        while let Some(l) = lines.next_if(|l| l.starts_with('|')) {
            let cells: Vec<&str> = l.trim_matches('|').split('|').map(str::trim).collect();
            let field = cells[1].trim_matches('`').to_string();
            rows.push((cells[0].parse().unwrap(), field, cells[2].to_string()));
        }
        out.push((format!("grm_{name}"), nums[0], nums[1], rows));
    }
    out
}

#[test]
fn every_record_on_the_page_is_laid_out_as_the_code_lays_it_out() {
    let code = [
        (
            "grm_TickRecord",
            rows!(TickRecord; tick, start_ns, wake_ns, input_ns, elastic_ns,
                reconstruction_ns, summation_ns, update_ns, collision_ns, publish_ns,
                total_ns, slack_ns, elements, vertices, separations, splits, screened,
                swept, recon_ops, recon_budget, queue, pending_faces, substeps,
                tool_force, skipped, miss, paused, tool, _pad, residual, iterations),
        ),
        (
            "grm_Feedback",
            rows!(Feedback; tick, time_ns, force, torque, contacts, tool, tool_id, _pad, pose_seq, pose_timestamp_ns),
        ),
        (
            "grm_Pose",
            rows!(Pose; seq, timestamp_ns, position, orientation, mode, buttons, tool_id, _pad),
        ),
        ("grm_Control", rows!(Control; seq, command, _pad)),
        (
            "grm_SnapshotHeader",
            rows!(SnapshotHeader; tick, time_ns, vertices, elements, tool_position,
                tool_orientation, tool_radius, tool_half_length, tool_mode, _pad),
        ),
        (
            "grm_TopologyHeader",
            rows!(TopologyHeader; version, start_tick, tick, elements, element_words,
                faces, hidden_faces, overflow, vertices, voxel_size, max_level, dims,
                per_level, _pad),
        ),
    ];
    let page = documented();
    let names: Vec<&str> = page.iter().map(|p| p.0.as_str()).collect();
    let code_names: Vec<&str> = code.iter().map(|c| c.0).collect();
    assert_eq!(names, code_names, "the page's records, in order");
    for ((name, (rows, size, align)), (_, doc_size, doc_align, doc_rows)) in
        code.into_iter().zip(&page)
    {
        assert_eq!(
            (size, align),
            (*doc_size, *doc_align),
            "{name}: size, align"
        );
        let code_rows: Vec<Row> = rows.iter().map(|r| r.0.clone()).collect();
        assert_eq!(&code_rows, doc_rows, "{name}: offset, field, type");
        // The rows cover the record, end to end.
        let mut end = 0;
        for ((offset, field, _), len) in &rows {
            assert_eq!(
                *offset, end,
                "{name}.{field} does not follow the field before"
            );
            end += len;
        }
        assert_eq!(end, size, "{name}: the fields end at its size");
    }
}
