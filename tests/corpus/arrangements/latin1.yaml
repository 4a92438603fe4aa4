# expect: not UTF-8
description: café
