# expect: field 'objects'
objects: []
