"""C code generation: generate -> build -> load (:mod:`.compilation`), the compiled closed-loop
library (:mod:`.library`), ``regen`` (:mod:`.regen`) and the standalone C99 controller export
(:mod:`.embed`).  Import from the submodules."""
