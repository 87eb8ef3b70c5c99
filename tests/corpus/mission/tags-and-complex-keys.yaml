--- !!binary
? [a, {b: c}]
: &x !!set {? *x}
version: 1
