//! The proto's own conventions, checked on its text: every numeric field's
//! comment ends with its unit in brackets ([s], [K], [W/m²], [-] for ratios
//! and counts), so that no unit is left to a field name.

const PROTO: &str = include_str!("../proto/calor/v1/calor.proto");

#[test]
fn every_numeric_field_documents_its_unit() {
    let numeric = ["double", "float", "int32", "int64", "uint32", "uint64", "sint32", "sint64", "fixed64"];
    let mut comment = String::new();
    let mut missing = Vec::new();
    let mut fields = 0;
    for line in PROTO.lines().map(str::trim) {
        if let Some(c) = line.strip_prefix("//") {
            comment.push_str(c);
            continue;
        }
        let words: Vec<&str> = line.split_whitespace().collect();
        let ty = if words.first() == Some(&"repeated") { words.get(1) } else { words.first() };
        if ty.is_some_and(|t| numeric.contains(t)) && line.ends_with(';') {
            fields += 1;
            let unit = comment.rfind('[').zip(comment.rfind(']')).is_some_and(|(a, b)| a < b)
                && comment.trim_end().trim_end_matches('.').ends_with(']');
            if !unit {
                missing.push(line.to_string());
            }
        }
        comment.clear();
    }
    assert!(fields > 50, "only {fields} numeric fields found: is the parser reading the file?");
    assert!(missing.is_empty(), "numeric fields without a [unit] at the end of their comment: {missing:#?}");
}
