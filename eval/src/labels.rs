//! The label files (`data/*/labels.csv`, convention in `docs/CONVENTIONS.md`).

use std::path::Path;

/// One labelled image.
#[derive(Clone, Debug, PartialEq)]
pub struct Label {
    /// File name, relative to the label file's folder.
    pub file: String,
    /// Whether a pipe is visible.
    pub pipe_present: bool,
    /// Axis angle, degrees, when labelled.
    pub angle_deg: Option<f64>,
    /// Axis offset on the middle row, pixels, when labelled.
    pub offset_px: Option<f64>,
    /// Width across the axis at the middle row, pixels, when labelled.
    pub width_px: Option<f64>,
}

/// Reads a label CSV: a header naming at least `file,pipe_present,angle_deg,
/// offset_px,width_px`, then one row per image; fields may be quoted with `"`
/// (a doubled `""` inside quotes is a quote). Empty numeric fields are `None`.
pub fn read_labels(path: &Path) -> Result<Vec<Label>, String> {
    let text = std::fs::read_to_string(path).map_err(|e| format!("{}: {e}", path.display()))?;
    parse_labels(&text).map_err(|e| format!("{}: {e}", path.display()))
}

/// Parses label CSV text (see [`read_labels`]).
pub fn parse_labels(text: &str) -> Result<Vec<Label>, String> {
    let mut rows = split_csv(text);
    if rows.is_empty() {
        return Err("empty label file".into());
    }
    let header = rows.remove(0);
    let col = |name: &str| {
        header
            .iter()
            .position(|h| h == name)
            .ok_or(format!("no column {name:?} in the header"))
    };
    let (cf, cp, ca, co, cw) = (
        col("file")?,
        col("pipe_present")?,
        col("angle_deg")?,
        col("offset_px")?,
        col("width_px")?,
    );
    let mut out = Vec::new();
    for (i, row) in rows.iter().enumerate() {
        let line = i + 2;
        let get = |c: usize| row.get(c).map(String::as_str).unwrap_or("");
        let num = |c: usize| -> Result<Option<f64>, String> {
            let v = get(c).trim();
            if v.is_empty() {
                return Ok(None);
            }
            v.parse::<f64>()
                .map(Some)
                .map_err(|_| format!("row {line}: {:?} is not a number", v))
        };
        let present = match get(cp).trim() {
            "1" => true,
            "0" => false,
            other => return Err(format!("row {line}: pipe_present must be 0 or 1, not {other:?}")),
        };
        out.push(Label {
            file: get(cf).to_string(),
            pipe_present: present,
            angle_deg: num(ca)?,
            offset_px: num(co)?,
            width_px: num(cw)?,
        });
    }
    Ok(out)
}

fn split_csv(text: &str) -> Vec<Vec<String>> {
    let mut rows = Vec::new();
    let mut row = Vec::new();
    let mut field = String::new();
    let mut quoted = false;
    let mut chars = text.chars().peekable();
    while let Some(c) = chars.next() {
        match (quoted, c) {
            (true, '"') if chars.peek() == Some(&'"') => {
                field.push('"');
                chars.next();
            }
            (true, '"') => quoted = false,
            (true, c) => field.push(c),
            (false, '"') => quoted = true,
            (false, ',') => row.push(std::mem::take(&mut field)),
            (false, '\n') => {
                row.push(std::mem::take(&mut field));
                if row.iter().any(|f| !f.trim().is_empty()) {
                    rows.push(std::mem::take(&mut row));
                }
                row.clear();
            }
            (false, '\r') => {}
            (false, c) => field.push(c),
        }
    }
    row.push(field);
    if row.iter().any(|f| !f.trim().is_empty()) {
        rows.push(row);
    }
    rows
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_quoted_fields_and_empty_numbers() {
        let t = "file,pipe_present,angle_deg,offset_px,width_px,notes\n\
                 a.jpg,1,51,-4,16,\"edges, \"\"roughly\"\"\"\n\
                 b.jpg,0,,,,none\n";
        let l = parse_labels(t).unwrap();
        assert_eq!(l.len(), 2);
        assert_eq!(l[0].angle_deg, Some(51.0));
        assert_eq!(l[0].offset_px, Some(-4.0));
        assert!(!l[1].pipe_present && l[1].angle_deg.is_none());
    }

    #[test]
    fn rejects_bad_rows_with_their_line() {
        let t = "file,pipe_present,angle_deg,offset_px,width_px\na,2,,,\n";
        assert!(parse_labels(t).unwrap_err().contains("row 2"));
        let t = "file,pipe_present,angle_deg,offset_px,width_px\na,1,x,,\n";
        assert!(parse_labels(t).unwrap_err().contains("row 2"));
        assert!(parse_labels("file,angle_deg\n").unwrap_err().contains("pipe_present"));
    }

    #[test]
    fn reads_the_shipped_real_labels() {
        let p = Path::new(env!("CARGO_MANIFEST_DIR")).join("../data/real/labels.csv");
        let l = read_labels(&p).unwrap();
        assert_eq!(l.len(), 12);
        assert_eq!(l.iter().filter(|l| !l.pipe_present).count(), 2);
    }
}
