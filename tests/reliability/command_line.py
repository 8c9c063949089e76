"""Bad command lines, and command lines that must do what they say."""

from reliability import Case, run_args

CASES = [
    Case("steps-negative", "`--steps -5`", ["run", "falling-block", "--steps", "-5"], 2,
         ["--steps must be a whole number >= 0, got -5"]),
    Case("end-time-nan", "`--end-time \"nan Myr\"`", ["run", "falling-block", "--end-time", "nan Myr"], 2,
         ["'nan Myr' is not finite"]),
    Case("end-time-negative", "`--end-time -1`", ["run", "falling-block", "--end-time", "-1"], 2,
         ["--end-time must be a finite model time >= 0"]),
    Case("out-empty", "`--out \"\"`", ["run", "falling-block", "--out", ""], 2, ["--out must name a folder"]),
    Case("unknown-model", "a model name that is neither a file nor a built-in model",
         ["run", "falling-blok", "--out", "{tmp}/out"], 2, ["falling-blok", "falling-block"]),
    Case("out-is-a-file", "`--out` naming a regular file", run_args("falling-block"), 2,
         ["out' is a file, not a folder"], files={"out": "not a folder\n"}),
    Case("end-time-bare-number", "`--end-time 0.001` on a nondimensional model (a bare number is model time)",
         run_args("blankenbach-1a", steps=1000) + ["--end-time", "0.001"], 0,
         ["t = 0.001 (end time 0.001 reached)"]),
]
