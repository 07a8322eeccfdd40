"""What one ``shh generate`` run emits: band counts, levels, backends, precisions, convention and
methods (:class:`GenerateOptions`).  The configuration knows the registries of backends and SH
methods only; the products (the SH kernels, the lighting program, the grid builder, the lookups)
read it, and ``derive.codegen.emit`` composes them."""
from __future__ import annotations

from dataclasses import dataclass

from ..conventions import LEVELS, MAX_BANDS, PRECISIONS, Level, check_bands, condon_shortley_text
from .backends import BACKENDS
from .methods import METHODS, Method


@dataclass(frozen=True)
class GenerateOptions:
    bands: tuple = tuple(range(1, MAX_BANDS + 1))
    levels: tuple = LEVELS
    backends: tuple = tuple(BACKENDS)
    precisions: tuple = PRECISIONS
    condon_shortley: bool = True
    methods: tuple = ("ssh",)

    def __post_init__(self):
        for b in self.bands:
            check_bands(b)
        object.__setattr__(self, "levels", tuple(Level.parse(l) for l in self.levels))
        for name, registry, what in ((self.backends, BACKENDS, "backend"), (self.methods, METHODS, "method")):
            bad = [n for n in name if n not in registry]
            if bad:
                raise ValueError(f"{what} must be among {', '.join(registry)}, got {', '.join(bad)}")
        bad = [p for p in self.precisions if p not in PRECISIONS]
        if bad:
            raise ValueError(f"precision must be among {', '.join(PRECISIONS)}, got {', '.join(bad)}")

    def bands_for(self, program: Method | str, backend: str) -> tuple:
        """The band counts emitted for ``program`` (a Method, or the name of an SH method) on
        ``backend``.  A composing backend (C++) emits every band count up to the largest
        requested: L needs the degrees below it."""
        m, b = (METHODS[program] if isinstance(program, str) else program), BACKENDS[backend]
        if backend not in m.backends:
            return ()
        wanted = m.bands(self.bands)
        if b.composes_degrees and wanted:
            return tuple(range(1, max(wanted) + 1))
        return wanted

    def horizon(self, program: Method | str) -> int:
        """The largest L any backend emits for ``program`` (0 for none): every kernel of it is cut
        from the program of that many degrees."""
        return max((max(self.bands_for(program, b), default=0) for b in self.backends), default=0)

    def command(self) -> str:
        """The command line that regenerates exactly these files (without --out)."""
        parts = ["shh generate", f"--bands {format_bands(self.bands)}", f"--levels {','.join(self.levels)}",
                 f"--backends {','.join(self.backends)}", f"--precision {','.join(self.precisions)}"]
        if not self.condon_shortley:
            parts.append("--no-condon-shortley")
        if self.methods != ("ssh",):
            parts.append(f"--methods {','.join(self.methods)}")
        return " ".join(parts)

    @property
    def convention(self) -> str:
        return condon_shortley_text(self.condon_shortley)

    def common_context(self) -> dict:
        """What every template is rendered with."""
        return dict(command=self.command(), convention=self.convention, options=self,
                    levels=self.levels, all_levels=LEVELS)


def format_bands(bands) -> str:
    """(1, 2, 3, 4, 8) -> '1-4,8'."""
    runs, bands = [], sorted(bands)
    for b in bands:
        if runs and b == runs[-1][1] + 1:
            runs[-1][1] = b
        else:
            runs.append([b, b])
    return ",".join(str(a) if a == b else f"{a}-{b}" for a, b in runs)
