"""interseg_cli.online"""
