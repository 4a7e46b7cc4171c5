//! CSV output of the offline reports (`vesseld sweep`, `vesseld
//! multirate`), written by the csv crate: a field holding a comma, a quote
//! or a line break (a scene's path, a model's name) is quoted as RFC 4180
//! says, where the hand-built lines it replaced would have split it. The
//! numbers arrive formatted by their report, which says how many digits
//! each deserves.

/// `header` then `rows` as CSV text.
pub fn table<R, F>(header: &[&str], rows: R) -> String
where
    R: IntoIterator<Item = Vec<F>>,
    F: AsRef<[u8]>,
{
    let mut w = csv::Writer::from_writer(Vec::new());
    // Writing into memory fails only on a row of another length than the
    // header's, which is the caller's bug and says so.
    w.write_record(header).expect("a CSV header into memory");
    for row in rows {
        w.write_record(row)
            .expect("a CSV row of the header's length into memory");
    }
    let bytes = w.into_inner().expect("CSV into memory");
    String::from_utf8(bytes).expect("CSV of UTF-8 fields is UTF-8")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_field_with_a_comma_or_a_quote_is_quoted_and_reads_back_as_it_was() {
        let text = table(
            &["scene", "n"],
            [
                vec!["a, b.toml".to_string(), "1".into()],
                vec!["say \"x\"".into(), "2".into()],
            ],
        );
        assert_eq!(text, "scene,n\n\"a, b.toml\",1\n\"say \"\"x\"\"\",2\n");
        let mut r = csv::Reader::from_reader(text.as_bytes());
        let back: Vec<Vec<String>> = r
            .records()
            .map(|rec| rec.unwrap().iter().map(str::to_string).collect())
            .collect();
        assert_eq!(back[0], ["a, b.toml", "1"]);
        assert_eq!(back[1], ["say \"x\"", "2"]);
    }
}
