//! The name a plug-in goes by before its hello: the program its command actually runs, seen
//! through launchers (`env VAR=1 python3 filter.py` is `filter.py`, not `env`).

use std::path::Path;

/// The file name of a word (`/usr/bin/python3` → `python3`).
fn base(word: &str) -> &str {
    Path::new(word).file_name().and_then(|n| n.to_str()).unwrap_or(word)
}

/// Whether option `opt` of program `name` takes the next word as its argument.
fn takes_argument(name: &str, opt: &str) -> bool {
    let opts: &[&str] = match name {
        "env" => &["-u", "--unset", "-C", "--chdir"],
        "nice" => &["-n", "--adjustment"],
        "timeout" => &["-k", "--kill-after", "-s", "--signal"],
        "stdbuf" => &["-i", "-o", "-e"],
        "taskset" => &["-c", "--cpu-list"],
        "ionice" => &["-c", "-n", "-p", "-P", "-u"],
        "uv" | "poetry" | "pipenv" | "pdm" | "hatch" | "rye" | "pixi" => &[
            "--with",
            "--python",
            "-p",
            "--project",
            "--directory",
            "--env-file",
            "--group",
            "--extra",
            "-e",
        ],
        "conda" | "mamba" | "micromamba" => &["-n", "--name", "-p", "--prefix", "--cwd"],
        "node" | "deno" | "bun" => &["-r", "--require", "--import"],
        "ruby" | "julia" => &["-r", "-I"],
        "perl" => &["-I", "-M"],
        n if n.starts_with("python") || n.starts_with("pypy") => &["-W", "-X", "-Q"],
        _ => &[],
    };
    opts.contains(&opt)
}

/// The program `argv` runs, by the file name of its script or executable: launchers (`env`,
/// `nice`, `timeout`, `uv run`, `conda run`, …) and interpreters (`python3`, `sh`, `node`, …)
/// are looked through to the script they run; `python -m MODULE` is `MODULE`; `sh -c 'CMD'` is
/// CMD's program. Falls back to the first word's file name.
pub(super) fn launched_program(argv: &[String]) -> String {
    let fallback = || argv.first().map_or_else(String::new, |w| base(w).to_string());
    let mut i = 0;
    // At most a few launchers deep; each round consumes at least one word.
    while let Some(word) = argv.get(i) {
        let name = base(word);
        let next = argv.get(i + 1).map(String::as_str);
        let launcher = matches!(
            name,
            "env" | "nice" | "nohup" | "stdbuf" | "ionice" | "chrt" | "taskset" | "timeout" | "time" | "exec"
        );
        let runner = matches!(
            name,
            "uv" | "poetry" | "pipenv" | "pdm" | "hatch" | "rye" | "conda" | "mamba" | "micromamba" | "pixi"
        ) && next == Some("run");
        let interpreter = name.starts_with("python")
            || name.starts_with("pypy")
            || matches!(
                name,
                "sh" | "bash"
                    | "zsh"
                    | "dash"
                    | "ksh"
                    | "node"
                    | "ruby"
                    | "perl"
                    | "Rscript"
                    | "julia"
                    | "lua"
                    | "php"
                    | "deno"
                    | "bun"
            );
        if !(launcher || runner || interpreter) {
            return name.to_string();
        }
        i += if runner { 2 } else { 1 };
        if matches!(name, "deno" | "bun") && argv.get(i).map(String::as_str) == Some("run") {
            i += 1;
        }
        // Options (and `VAR=value` for env) up to the program or script.
        let mut positional_to_skip = usize::from(matches!(name, "timeout" | "chrt"))
            + usize::from(name == "taskset" && !argv[i..].iter().any(|w| w == "-c" || w == "--cpu-list"));
        while let Some(w) = argv.get(i) {
            let w = w.as_str();
            if interpreter && (w == "-c" || w == "-e") {
                // Code on the command line: a shell's names its program, an interpreter's none.
                return match argv.get(i + 1) {
                    Some(code) if matches!(name, "sh" | "bash" | "zsh" | "dash" | "ksh") => {
                        shell_words::split(code)
                            .ok()
                            .filter(|a| !a.is_empty())
                            .map_or_else(|| name.to_string(), |a| launched_program(&a))
                    }
                    _ => name.to_string(),
                };
            }
            if interpreter && w == "-m" {
                return argv.get(i + 1).map_or_else(|| name.to_string(), Clone::clone);
            }
            if w == "--" {
                i += 1;
                break;
            }
            if w.starts_with('-') && w.len() > 1 {
                i += if takes_argument(name, w) { 2 } else { 1 };
            } else if name == "env" && w.contains('=') {
                i += 1;
            } else if positional_to_skip > 0 {
                positional_to_skip -= 1;
                i += 1;
            } else {
                break;
            }
        }
        if interpreter {
            return argv.get(i).map_or_else(|| name.to_string(), |w| base(w).to_string());
        }
    }
    fallback()
}

#[cfg(test)]
mod tests {
    use super::launched_program;

    fn name(cmd: &str) -> String {
        launched_program(&shell_words::split(cmd).unwrap())
    }

    /// Launchers and interpreters are looked through to the script or program they run.
    #[test]
    fn a_plugin_is_named_after_the_program_its_command_runs() {
        for (cmd, want) in [
            ("./myfilter", "myfilter"),
            ("/opt/bin/arekf-bench plugin ekf", "arekf-bench"),
            ("python3 filters/mine.py --fast", "mine.py"),
            ("/work/.venv/bin/python -u -W ignore mine.py", "mine.py"),
            ("python3 -m mypkg.filter", "mypkg.filter"),
            ("python3 -c 'import x'", "python3"),
            ("env FOO=1 -u BAR python3 mine.py", "mine.py"),
            ("env -i PATH=/bin ./cfilter 3", "cfilter"),
            ("nice -n 5 timeout 30 ./cfilter", "cfilter"),
            ("taskset 0x1 ./cfilter", "cfilter"),
            ("taskset -c 0 ./cfilter", "cfilter"),
            ("uv run --with numpy mine.py", "mine.py"),
            ("conda run -n bench python mine.py", "mine.py"),
            ("sh -c 'exec python3 mine.py 2>/dev/null'", "mine.py"),
            ("bash run.sh", "run.sh"),
            ("node dist/filter.js", "filter.js"),
            ("env", "env"),
            ("python3", "python3"),
        ] {
            assert_eq!(name(cmd), want, "{cmd}");
        }
    }
}
