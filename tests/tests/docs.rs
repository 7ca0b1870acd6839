//! Generated parts of the documentation match what they are generated from; `HILRIG_BLESS=1`
//! rewrites them.

use rig_tests::workspace;

/// Replaces the text between `<!-- NAME:begin -->` and `<!-- NAME:end -->` in `text`.
fn splice(text: &str, name: &str, body: &str) -> String {
    let (begin, end) = (
        format!("<!-- {name}:begin -->\n"),
        format!("<!-- {name}:end -->"),
    );
    let start = text.find(&begin).expect("begin marker") + begin.len();
    let stop = text[start..].find(&end).expect("end marker") + start;
    format!("{}{body}{}", &text[..start], &text[stop..])
}

#[test]
fn the_readme_lists_the_channel_table() {
    let path = workspace().join("README.md");
    let readme = std::fs::read_to_string(&path).unwrap();
    let generated = splice(&readme, "channels", &recording::channels::markdown());
    if std::env::var_os("HILRIG_BLESS").is_some() {
        std::fs::write(&path, &generated).unwrap();
    }
    assert!(
        std::fs::read_to_string(&path).unwrap() == generated,
        "README.md's channel table is not recording::channels::CHANNELS: regenerate it with \
         `HILRIG_BLESS=1 cargo test -p hilrig-tests --test docs`"
    );
}

/// The channel table for the Python checks (`tests/validate_mcap.py`), so that they take the
/// cyclic channels from the table and not from a list of their own.
#[test]
fn the_python_checks_read_the_channel_table() {
    let path = workspace().join("tests/channels.json");
    let generated = recording::channels::json_table();
    if std::env::var_os("HILRIG_BLESS").is_some() {
        std::fs::write(&path, &generated).unwrap();
    }
    assert!(
        std::fs::read_to_string(&path).unwrap_or_default() == generated,
        "tests/channels.json is not recording::channels::CHANNELS: regenerate it with \
         `HILRIG_BLESS=1 cargo test -p hilrig-tests --test docs`"
    );
}
