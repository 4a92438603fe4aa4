# expect: field 'slack.quadratic'
slack: {quadratic: .inf}
