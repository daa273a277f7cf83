"""Scripted fault campaigns: a TOML file of scenarios (`spec`), flown over the bus in lockstep by
the runner (`runner`), scored (`metrics`) and reported (`report`). `ftc campaign run FILE`."""
