//! `report.html`: the report's markdown as one self-contained page, each figure inlined
//! as a data URI, so that it can be mailed or archived as one file.
//!
//! The markdown is the subset the reports write: headings, paragraphs, `- ` lists,
//! pipe tables, images on a line of their own, `code` and **bold**. On load the page
//! counts the images that did not decode into `data-broken-images` on its body (what
//! a headless browser's test reads).

use crate::error::{Error, Result};
use std::fmt::Write as _;
use std::path::Path;

/// The page for `md`, its images read from `dir`.
pub fn page(md: &str, dir: &Path, title: &str) -> Result<String> {
    let mut body = String::new();
    let mut para: Vec<String> = Vec::new();
    let mut list = false;
    let mut table: Vec<&str> = Vec::new();
    let flush = |body: &mut String, para: &mut Vec<String>, list: &mut bool, table: &mut Vec<&str>| {
        if !para.is_empty() {
            let _ = writeln!(body, "<p>{}</p>", para.join(" "));
            para.clear();
        }
        if *list {
            body.push_str("</ul>\n");
            *list = false;
        }
        if !table.is_empty() {
            body.push_str(&table_html(table));
            table.clear();
        }
    };
    for line in md.lines() {
        let t = line.trim_end();
        if t.starts_with('|') {
            if table.is_empty() {
                flush(&mut body, &mut para, &mut list, &mut table);
            }
            table.push(t);
            continue;
        }
        if !table.is_empty() {
            flush(&mut body, &mut para, &mut list, &mut table);
        }
        if t.is_empty() {
            flush(&mut body, &mut para, &mut list, &mut table);
        } else if let Some((level, text)) = heading(t) {
            flush(&mut body, &mut para, &mut list, &mut table);
            let _ = writeln!(body, "<h{level}>{}</h{level}>", inline(text));
        } else if let Some((alt, file)) = image(t) {
            flush(&mut body, &mut para, &mut list, &mut table);
            let path = dir.join(file);
            let bytes = std::fs::read(&path).map_err(|source| Error::Io { path: path.clone(), source })?;
            let _ = writeln!(
                body,
                "<figure><img alt=\"{}\" src=\"data:image/png;base64,{}\"><figcaption>{}</figcaption></figure>",
                escape(alt),
                base64(&bytes),
                escape(file)
            );
        } else if let Some(item) = t.trim_start().strip_prefix("- ") {
            if !para.is_empty() {
                flush(&mut body, &mut para, &mut list, &mut table);
            }
            if !list {
                body.push_str("<ul>\n");
                list = true;
            }
            let _ = writeln!(body, "<li>{}</li>", inline(item));
        } else if list && line.starts_with("  ") {
            // A list item's continuation line.
            body.insert_str(body.len() - "</li>\n".len(), &format!(" {}", inline(t.trim())));
        } else {
            if list {
                flush(&mut body, &mut para, &mut list, &mut table);
            }
            para.push(inline(t.trim_end_matches("  ")));
        }
    }
    flush(&mut body, &mut para, &mut list, &mut table);
    Ok(format!(
        "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\"><title>{}</title>\n<style>{STYLE}</style>\n\
         <script>window.addEventListener('load', () => {{ const broken = [...document.images].filter(i => !(i.complete \
         && i.naturalWidth > 0)).length; document.body.setAttribute('data-broken-images', String(broken)); }});</script>\n\
         </head><body>\n{body}</body></html>\n",
        escape(title)
    ))
}

const STYLE: &str = "body{font-family:sans-serif;max-width:1150px;margin:2em auto;padding:0 1em;color:#222;line-height:1.45}\
table{border-collapse:collapse;margin:1em 0;font-size:0.9em}td,th{border:1px solid #bbb;padding:3px 7px;text-align:left}\
th{background:#eee}code{background:#f3f3f3;padding:0 3px}img{max-width:100%}figure{margin:1em 0}\
figcaption{color:#666;font-size:0.85em}";

fn heading(t: &str) -> Option<(usize, &str)> {
    let level = t.bytes().take_while(|&b| b == b'#').count();
    (1..=4).contains(&level).then(|| t[level..].strip_prefix(' ')).flatten().map(|text| (level, text))
}

/// `![alt](file)` alone on its line.
fn image(t: &str) -> Option<(&str, &str)> {
    let rest = t.trim().strip_prefix("![")?;
    let (alt, rest) = rest.split_once("](")?;
    let file = rest.strip_suffix(')')?;
    (!file.contains(['(', ')', ' ', '/'])).then_some((alt, file))
}

fn table_html(rows: &[&str]) -> String {
    let cells = |r: &str| -> Vec<String> {
        let r = r.trim().trim_start_matches('|').trim_end_matches('|');
        r.split('|').map(|c| inline(c.trim())).collect()
    };
    let mut s = String::from("<table>\n");
    for (i, r) in rows.iter().enumerate() {
        if i == 1 && r.contains("---") {
            continue;
        }
        let tag = if i == 0 { "th" } else { "td" };
        let row: Vec<String> = cells(r).into_iter().map(|c| format!("<{tag}>{c}</{tag}>")).collect();
        let _ = writeln!(s, "<tr>{}</tr>", row.join(""));
    }
    s.push_str("</table>\n");
    s
}

/// `code`, **bold** and the escapes of the text between them.
fn inline(t: &str) -> String {
    let mut out = String::new();
    for (i, part) in t.split('`').enumerate() {
        if i % 2 == 1 {
            let _ = write!(out, "<code>{}</code>", escape(part));
        } else {
            for (j, p) in part.split("**").enumerate() {
                if j % 2 == 1 {
                    let _ = write!(out, "<b>{}</b>", escape(p));
                } else {
                    out.push_str(&escape(p));
                }
            }
        }
    }
    out
}

fn escape(t: &str) -> String {
    t.replace('&', "&amp;").replace('<', "&lt;").replace('>', "&gt;").replace('"', "&quot;")
}

/// Standard base64 with padding (RFC 4648).
fn base64(bytes: &[u8]) -> String {
    const A: &[u8; 64] = b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
    let mut s = String::with_capacity(bytes.len().div_ceil(3) * 4);
    for c in bytes.chunks(3) {
        let n = (c[0] as u32) << 16 | (*c.get(1).unwrap_or(&0) as u32) << 8 | *c.get(2).unwrap_or(&0) as u32;
        for k in 0..4 {
            if k <= c.len() {
                s.push(A[(n >> (18 - 6 * k) & 63) as usize] as char);
            } else {
                s.push('=');
            }
        }
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn base64_matches_rfc_4648s_vectors() {
        for (plain, coded) in [
            ("", ""),
            ("f", "Zg=="),
            ("fo", "Zm8="),
            ("foo", "Zm9v"),
            ("foob", "Zm9vYg=="),
            ("foobar", "Zm9vYmFy"),
        ] {
            assert_eq!(base64(plain.as_bytes()), coded);
        }
    }

    #[test]
    fn the_markdown_the_reports_write_becomes_its_html() {
        let md = "# Title\n\nSome `code` and **bold** <x>.\n\n- one\n  more\n- two\n\n| a | b |\n|---|---|\n| 1 | 2 |\n";
        let html = page(md, Path::new("."), "t").unwrap();
        assert!(html.contains("<h1>Title</h1>"));
        assert!(html.contains("<p>Some <code>code</code> and <b>bold</b> &lt;x&gt;.</p>"));
        assert!(html.contains("<li>one more</li>\n<li>two</li>"));
        assert!(html.contains("<tr><th>a</th><th>b</th></tr>\n<tr><td>1</td><td>2</td></tr>"));
    }
}
