# expect: contains it
objects: &o [*o]
