//! The HTML episode viewer in a real headless browser, offline: `mrs render SCENARIO --policy random
//! -o episode.html`, opened by chromium from a `file://` address (with and without `#step=N`) and its DOM
//! dumped after the page's script ran: the slider spans every frame, the frame shown and the step label
//! follow the address, and the console reports nothing (no script error).
//!
//! Chromium is found on PATH or named by `MRS_CHROMIUM`; `scripts/provision-browser.sh` (run by
//! `scripts/test.sh`) installs it. Without one the test fails, saying so.

use std::fs::File;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use crate::support::code_and_stderr as mrs;

/// How long one browser run may take before the test gives up on it.
const BROWSER_TIMEOUT: Duration = Duration::from_secs(60);

/// The browser: `MRS_CHROMIUM`, else `chromium` on PATH.
fn chromium() -> PathBuf {
    if let Some(p) = std::env::var_os("MRS_CHROMIUM") {
        return p.into();
    }
    let path = std::env::var_os("PATH").unwrap_or_default();
    std::env::split_paths(&path).map(|d| d.join("chromium")).find(|p| p.is_file()).unwrap_or_else(|| {
        panic!(
            "no chromium on PATH and MRS_CHROMIUM unset: the HTML viewer test needs a headless browser; \
             run scripts/provision-browser.sh (scripts/test.sh does) or set MRS_CHROMIUM"
        )
    })
}

/// What the browser made of a page: the DOM after its script ran, and the browser's log.
struct Browsed {
    dom: String,
    log: String,
}

/// Opens `page#fragment` in headless chromium with a fresh profile and dumps its DOM.
fn browse(page: &Path, fragment: &str, work: &Path) -> Browsed {
    let profile = tempfile::tempdir_in(work).unwrap();
    let (dom_path, log_path) =
        (work.join(format!("dom{fragment}.html")), work.join(format!("log{fragment}.txt")));
    let url = format!(
        "file://{}{}",
        page.display(),
        if fragment.is_empty() { String::new() } else { format!("#{fragment}") }
    );
    let mut child = Command::new(chromium())
        .args([
            "--headless",
            "--no-sandbox",
            "--disable-gpu",
            "--no-first-run",
            "--disable-extensions",
            "--disable-background-networking",
            "--disable-component-update",
            "--disable-sync",
            "--enable-logging=stderr",
            "--v=0",
        ])
        .arg(format!("--user-data-dir={}", profile.path().display()))
        .args(["--dump-dom", &url])
        .stdin(Stdio::null())
        .stdout(File::create(&dom_path).unwrap())
        .stderr(File::create(&log_path).unwrap())
        .spawn()
        .unwrap_or_else(|e| panic!("cannot start {}: {e}", chromium().display()));
    let started = Instant::now();
    let status = loop {
        if let Some(status) = child.try_wait().unwrap() {
            break status;
        }
        if started.elapsed() > BROWSER_TIMEOUT {
            let _ = child.kill();
            panic!("chromium did not finish {url} within {BROWSER_TIMEOUT:?}");
        }
        std::thread::sleep(Duration::from_millis(20));
    };
    let log = std::fs::read_to_string(&log_path).unwrap();
    assert!(status.success(), "chromium failed on {url}: {status}\n{log}");
    Browsed { dom: std::fs::read_to_string(&dom_path).unwrap(), log }
}

/// The value of attribute `name` in the start tag `tag` (`<div a="…" …>`).
fn attr<'a>(tag: &'a str, name: &str) -> Option<&'a str> {
    let key = format!(" {name}=\"");
    let start = tag.find(&key)? + key.len();
    Some(&tag[start..start + tag[start..].find('"')?])
}

/// The start tags of the elements `<name` in `html` whose start tag contains `marker`.
fn start_tags<'a>(html: &'a str, name: &str, marker: &str) -> Vec<&'a str> {
    html.match_indices(&format!("<{name} "))
        .map(|(i, _)| &html[i..i + html[i..].find('>').map_or(0, |e| e + 1)])
        .filter(|t| t.contains(marker))
        .collect()
}

/// Steps of the frames the browser shows (`display: block`).
fn shown_steps(dom: &str) -> Vec<String> {
    start_tags(dom, "div", "class=\"frame\"")
        .into_iter()
        .filter(|t| attr(t, "style").is_some_and(|s| s.contains("display: block")))
        .filter_map(|t| attr(t, "data-step").map(String::from))
        .collect()
}

/// The text of the step label (`<span id="label">`).
fn step_label(dom: &str) -> String {
    let open = "<span id=\"label\">";
    let start = dom.find(open).expect("the page has a step label") + open.len();
    dom[start..start + dom[start..].find("</span>").unwrap()].to_string()
}

/// The browser's console messages (script errors among them), as chromium logs them to stderr.
fn console_messages(log: &str) -> Vec<&str> {
    log.lines().filter(|l| l.contains(":CONSOLE") || l.contains("Uncaught")).collect()
}

#[test]
fn the_html_viewer_runs_in_a_headless_browser_and_follows_the_address() {
    let work = Path::new(env!("CARGO_TARGET_TMPDIR")).join("render_browser");
    let _ = std::fs::remove_dir_all(&work);
    std::fs::create_dir_all(&work).unwrap();
    let page = work.join("episode.html");
    let scenario = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios/scenario3.ron");
    let (code, err) = mrs(&[
        "render",
        &scenario.display().to_string(),
        "--policy",
        "random",
        "--seed",
        "1",
        "-o",
        &page.display().to_string(),
    ]);
    assert_eq!(code, 0, "{err}");
    let html = std::fs::read_to_string(&page).unwrap();
    let frames = start_tags(&html, "div", "class=\"frame\"").len();
    assert!(frames > 5, "an episode of several steps: {frames} frames");

    let opened = browse(&page, "", &work);
    assert_eq!(console_messages(&opened.log), Vec::<&str>::new(), "the page logged to the console");
    let slider = start_tags(&opened.dom, "input", "id=\"step\"");
    assert_eq!(slider.len(), 1, "one step slider: {slider:?}");
    assert_eq!(attr(slider[0], "type"), Some("range"));
    assert_eq!(
        attr(slider[0], "max"),
        Some((frames - 1).to_string().as_str()),
        "the slider spans every frame"
    );
    assert_eq!(shown_steps(&opened.dom), ["0"], "the first frame alone is shown");
    assert!(step_label(&opened.dom).starts_with("0 / "), "{}", step_label(&opened.dom));

    let at_five = browse(&page, "step=5", &work);
    assert_eq!(console_messages(&at_five.log), Vec::<&str>::new(), "the page logged to the console");
    assert_eq!(shown_steps(&at_five.dom), ["5"], "#step=5 shows frame 5 alone");
    let label = step_label(&at_five.dom);
    assert!(label.starts_with("5 / ") && label.contains(" — "), "{label}");
}
